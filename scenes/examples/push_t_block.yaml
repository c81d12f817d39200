# The Push-T benchmark's T block (objects/t_block.yaml: a non-convex footprint split into two convex prisms)
# pushed on its bar from the paper's start 1 to the paper's target, at three contact offsets.
name: push_t_block
surface: planar
object: objects/t_block.yaml
start: [0, 0, 0, 0, 0, 0]
target: [0, 200, 400, 0, 0, 0]
placement: face
contact_offset_mm: [-20, 0, 20]
trials: 1
seed: 0
max_moves: 250
