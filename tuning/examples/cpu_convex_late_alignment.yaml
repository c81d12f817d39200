# The convex surface's late-alignment schedule on a 2-core CPU (~25 min), held-out against Gains.paper():
#   mjx-push tune tuning/examples/cpu_convex_late_alignment.yaml --out out/tune_convex
# cpu_concave_late_alignment.yaml's job on the convex surface (same trials, start, coordinates). The hand sweep
# that raised align_kp to 0.6 below ~130 mm (zone kept) moved the convex mean only from 9.07 to 8.39 mm
# (30 trials, benchmarks/RESULTS.md, *A stronger alignment 60-130 mm from the target*); its diagonal starts 1
# and 3 carry the error (10-13 mm), start 2, held out here, gave 1.3-5.1 mm a prism. Read the held-out table
# with that in mind: it is not the surface's mean over the paper's three starts.
extends: cpu_concave_late_alignment.yaml
name: cpu_convex_late_alignment
surfaces: [convex]
