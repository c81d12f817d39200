# An L-shaped prism (objects/l_shape.yaml: a non-convex footprint, two convex prisms) pushed on its long
# side from the paper's start 1 to the paper's target.
name: l_shape
surface: planar
object: objects/l_shape.yaml
start: [0, 0, 0, 0, 0, 0]
target: [0, 200, 400, 0, 0, 0]
placement: face
contact_offset_mm: [-10, 0, 10]
trials: 1
seed: 0
max_moves: 250
