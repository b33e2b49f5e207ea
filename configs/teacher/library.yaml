# Gait-library teacher, on top of a budget preset (`--preset quick --preset library`): the network is cloned from
# a library of measured open-loop gaits (t2r.sim.gait_library) instead of the searched patterns alone. The library
# is consulted at the nodes of a command lattice and blended between them (library_lookup: lattice), so the
# teacher is continuous in the command and the network can fit it; half of the training commands that are not
# straight ahead hold a yaw rate, as the command grid's episodes do (heading mode alone rarely asks for its
# ±0.5 rad/s). The sideways and turning gaits a left/right symmetric robot found on one side only are given to the
# other side too, mirrored (mirror_transfer; procedural frog: y- 0.02 -> 0.08 m/s, yaw- 0.58 -> 0.97 rad/s).
# The actor is a gait network of the command and the clock plus a feedback network of the whole observation
# (ppo.phase_harmonics; t2r.rl.networks): the teacher is a function of the command and the clock alone, which the
# gait network fits on states the robot drives to as well (procedural frog, reachable 0.114-0.123 -> 0.088-0.099 with
# sim.cmd_lattice_fraction=0.5; peer frog: PPO takes the clone from 2.8-3.5 to 3.5-5.3 m, drift 0.9-2.4 m).
# PPO explores the clone with gSDE (ppo.exploration): noise that is a function of the state, drawn anew each batch,
# at the white noise's std (peer frog, 4 seeds: PPO beat the clone on every seed, 2 of 4 with white noise; lateral
# drift 0.81-1.66 m against 1.03-4.28 m; procedural frog unchanged).
# Measured in docs/experiments.md (v0.14, v0.15, v0.17, v0.17.1, v0.20).
ppo:
  phase_harmonics: 2
  exploration: gsde
sim:
  cmd_yaw_rate_fraction: 0.5
  gait_prior:
    enabled: true
    use: clone
    library: true
    library_lookup: lattice
    clone_batch: 512
    mirror_transfer: true
