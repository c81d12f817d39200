name: sq_r0_start2_cnn
surface: planar
object:
  name: sq_r0
  vertices_mm:
  - - 0.0
    - 56.5685
  - - -56.5685
    - 0.0
  - - -0.0
    - -56.5685
  - - 56.5685
    - -0.0
  height_mm: 50
  mass_kg: 0.16
  friction: 0.5
  tip_friction: 1.0
start:
- 0
- 0
- 200
- -150
- 0
- 0
target:
- 0
- 200
- 400
- 0
- 0
- 0
placement: corner
trials: 10
seed: 11
perception: cnn
gains: paper
max_moves: 300
