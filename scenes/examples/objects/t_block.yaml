# The Push-T benchmark's T block (Diffusion Policy's real and simulated task; ManiSkill3's PushT-v1 replicates
# Diffusion Policy's CAD model): a 200 x 50 mm bar and a 150 x 50 mm stem, 40 mm thick. Here the stem points
# along the object's +x (the orientation notch sits on its end) and the bar's long side faces -x, so the
# `face` placement pushes the top of the T. Any simple polygon is split into convex prisms: this one into two.
name: t_block
vertices_mm: [[0, -100], [50, -100], [50, -25], [200, -25], [200, 25], [50, 25], [50, 100], [0, 100]]
height_mm: 40
density_g_cm3: 0.5     # a 3D-printed block, as the built-in prisms assume: 0.35 kg
friction: 0.5          # plastic on the foam, as the built-in prisms assume
rgba: [0.45, 0.5, 0.55, 1]
