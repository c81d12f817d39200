# A mesh file (objects/l_bracket.yaml names l_bracket.stl): an angle bracket, cut into two stacked boxes by the
# 2.5D decomposition (scenes/meshes.py), pushed from the paper's start 1 to the paper's target.
name: mesh_bracket
surface: planar
object: objects/l_bracket.yaml
start: [0, 0, 0, 0, 0, 0]
target: [0, 200, 400, 0, 0, 0]
placement: face
contact_offset_mm: [-10, 0, 10]
trials: 1
seed: 0
max_moves: 250
