# A U channel written as a list of parts (three boxes placed by offset_mm = [x, y] or [x, y, z_bottom]); mass and
# centre of mass come from the parts at density_g_cm3. Three prisms: more than the built-in union scene's two
# mesh slots, so it runs in a program of its own.
name: u_channel
parts:
  - {vertices_mm: [[0, 0], [90, 0], [90, 25], [0, 25]], height_mm: 45}
  - {vertices_mm: [[0, 0], [25, 0], [25, 55], [0, 55]], height_mm: 45, offset_mm: [0, 25]}
  - {vertices_mm: [[0, 0], [25, 0], [25, 55], [0, 55]], height_mm: 45, offset_mm: [65, 25]}
density_g_cm3: 0.5
friction: 0.5
rgba: [0.3, 0.6, 0.4, 1]
