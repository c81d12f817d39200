"""mjx_push.scenes (lives in scenes/ at the repository top level): the simulated world.

* :mod:`.objects`: pushed objects as unions of vertical convex prisms
  (``ObjectSpec``, ``Prism``, ``BUILTIN_OBJECTS``, outline / notch / mass helpers);
* :mod:`.surfaces`: the planar, convex and concave foam surfaces, all one
  MuJoCo heightfield (``SurfaceSpec``, ``height_mm``, ``hfield_data``);
* :mod:`.builder`: MJCF text and compiled models (``SceneOptions``,
  ``build_mjcf``, ``build_model``, ``SceneIndex``, ``with_surface``);
* :mod:`.union`: one scene for many objects (``build_union``), so that one
  compiled program pushes them all (``mjx-push reproduce --one-program``);
* :mod:`.export` / :mod:`.calibrate`: ``python -m mjx_push.scenes.export``
  writes scenes/mjcf/*.xml, ``python -m mjx_push.scenes.calibrate`` measures
  the contact softness recorded in scenes/README.md.
"""
