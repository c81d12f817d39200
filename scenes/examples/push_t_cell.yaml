# A Push-T comparison cell: the Push-T benchmark's T block (objects/t_block.yaml) starts 45 deg (+-20 deg) off
# its goal heading and ~470 mm from its goal, and the paper's controller pushes it on its bar to the paper's
# target. target_heading_deg (45 deg, Push-T's goal orientation) adds the final object yaw error, the object's
# distance from its goal pose and Push-T's coverage to results.json (mjx_push/target_pose.py, docs/objects.md).
name: push_t_cell
surface: planar
object: objects/t_block.yaml
start: [0, 0, 0, 0, 0, 0]
target: [0, 200, 400, 0, 0, 0]
target_heading_deg: 45
placement: face
contact_offset_mm: [-20, 0, 20]
contact_angle_deg: [-20, 0, 20]
trials: 3
seed: 0
max_moves: 250
