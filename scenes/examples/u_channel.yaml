# A U channel given as a list of parts (objects/u_channel.yaml: three boxes). Three prisms do not fit the built-in
# objects' union scene (two mesh slots: scenes.union.slot_misfit), so `mjx-push run` compiles it a program of
# its own, as it does for every scenario. The face placement pushes the flat outer side of one arm (-x).
name: u_channel
surface: planar
object: objects/u_channel.yaml
start: [0, 0, 0, 0, 0, 0]
target: [0, 200, 400, 0, 0, 0]
placement: face
contact_offset_mm: [-10, 0, 10]
trials: 1
seed: 0
max_moves: 250
