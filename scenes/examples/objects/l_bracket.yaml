# A mesh file: an angle bracket standing on one flange (l_bracket.stl, made by
# `python -m mjx_push.scenes.example_meshes`). The mesh's +z is up; `scale` is mm per mesh unit (1000 for a mesh
# in metres). It becomes stacked vertical prisms, one set per height band (scenes/meshes.py): here two boxes,
# exactly. Mass from the mesh's volume at density_g_cm3, centre of mass the mesh's own.
name: l_bracket
mesh: l_bracket.stl
scale: 1
tolerance_mm: 1.0
density_g_cm3: 1.24    # solid PLA
friction: 0.5
rgba: [0.6, 0.62, 0.68, 1]
