# Progress-gated reward, on top of a budget preset (`--preset quick [--preset library] --preset gated`): the
# tracking kernels and the heading/straightness kernels pay only in proportion to progress along the commanded
# path (t2r.sim.rewards.progress_gate), in place of the quick preset's linear heading and drift prices. Standing on
# a walking command earns nothing, and the clipped total stays above 0 on most steps: on the peer frog the zero
# action's forward-test return is 0 against its teacher's 33 (quick preset: 17.4 against 6.1), and 22-29 % of the
# training steps earn 0 (quick: 64-72 %). Measured in docs/experiments.md (v0.18): PPO then walks further
# (peer frog, 4 seeds: 5.0-6.0 m against 3.5-5.3 m) but tracks the reachable grid worse (0.143-0.200 against
# 0.136-0.196; procedural frog 0.100-0.114 against 0.099), so it stays opt-in.
sim:
  rewards:
    tracking_lin_vel: {gated: true}
    tracking_ang_vel: {gated: true}
    heading_error: 0.0
    lin_vel_path_cross: 0.0
    heading_hold: {weight: 0.5, gated: true}
    lin_vel_path_straight: {weight: 1.0, gated: true}
