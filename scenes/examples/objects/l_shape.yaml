# An L-shaped prism: a non-convex footprint, split into two convex prisms (it fits the built-in union scene's
# two mesh slots).
name: l_shape
vertices_mm: [[0, 0], [80, 0], [80, 30], [30, 30], [30, 100], [0, 100]]
height_mm: 50
mass_kg: 0.2
friction: 0.5
rgba: [0.85, 0.45, 0.1, 1]
