# Quick budget: sized for a 2-core laptop/CI box (minutes per robot, small networks).
text2mesh:
  candidates: 4
geometry:
  variants: 3
# sim/ppo: sized to teach a robot to walk on flat ground in minutes on 2 shared cores (see
# t2r.rl.protocol and docs/experiments.md). Under the identified servo (t2r.robot.servo) an
# open-loop search finds one periodic gait per direction; the policy network is behaviour-cloned
# from those gaits and then acts alone (sim.gait_prior.use: clone), and PPO fine-tunes it with
# little noise, a small fixed actor step and a critic warmed up first. Training commands keep
# their heading within ±0.5 rad and a third of them go straight ahead, as the evaluated forward
# test does. The best policy on the validation episodes (forward test + command grid) is kept,
# the clone itself included.
sim:
  n_envs: 128
  nthreads: 1
  self_collision: false     # frog legs never meet; contact cost dominates physics (saves ~4 %)
  tracking_window_s: 0.5    # ≈ one stride at 1.8 Hz
  gait_clock_hz: 1.8        # below the servo's bandwidth; the gait prior's frequency
  cmd_heading_relative: true  # heading targets within ±0.5 rad of the current heading: legged_gym's fresh ±π
  cmd_heading_max: 0.5        # targets make most of training a turn (the clone lost its gait by 1 M frames)
  cmd_forward_fraction: 0.3   # a third of the commands straight ahead, like the forward test
  gait_prior:
    enabled: true
    use: clone              # the network is cloned from the searched gaits and acts alone (action_source "policy")
    blend: dominant         # each command plays one tested gait (superposed gaits fall)
    observe_weights: true   # (use: residual) the blend weights in the observation, one residual per gait
    restart_below_score: 0.15 # x+ validated at < half the forward test's 0.3 m/s net of drift: 3 s episodes were too
                              # noisy for this robot, search again at 5 s (procedural frog: x+ score 0.002 -> 0.22;
                              # the peer frog's 0.22 never restarts)
  rewards:                  # per term: its weight (a number = the weight) and its own parameters
    tracking_lin_vel: {sigma: 0.1}   # official 0.25 is for 1 m/s commands; ours are <= 0.45 m/s
    tracking_ang_vel: {sigma: 0.25}  # the paper's σ for yaw: at σ 0.1 yaw gets no gradient and the robot circles
    feet_air_time: {target_s: 0.33}
    feet_stance_time: {target_s: 0.33}
    lin_vel_path_progress: 1.0  # progress along the commanded path, not the body's heading: body-frame progress paid
                                # the procedural frog for walking on while it turned away (3.76 m, lateral 2.08 m)
    heading_error: -2.0       # a linear price on |heading target − heading|: the validation return then sees a
                              # heading that wanders (procedural frog: PPO's policies drifted 0.7-0.9 m and were kept)
    lin_vel_path_cross: -5.0  # a linear price on drift: the searched gaits crab ~4 cm/s and hold the heading a
                              # few degrees off (0.6-1.3 m over the 20 s test); a body-frame cross price
                              # saw the crab only, and its validation return could not tell straight from drifting
ppo:
  hidden: [128, 128]
  total_frames: 2000000
  steps_per_env: 48         # 6 k-sample batches: half the updates of 24 steps, each less noisy
  epochs: 4
  minibatches: 2            # 3 k-sample minibatches: the learner costs < the physics
  lr: 1.0e-5                # the actor's; started at 1e-3, the KL rule's first iteration jumps off the gait
  lr_schedule: fixed        # (adaptive from 1e-3: validation 18.6 -> 17.9 at 200 k frames; fixed 1e-5: 18.9)
  critic_lr: 0.001          # the critic's own fixed lr
  init_log_std: -3.0        # TanhNormal on ±2.4: action std 0.12, joint noise 0.06 rad (0.16 rad stops the gait)
  critic_warmup_iters: 10
  keep_best: val_mean_return
  patience: 3               # PPO loses the gait after 0.6-0.8 M frames: stop 3 evaluations after the best
  threads: 1
  async_collection: true    # the next batch is collected on the second core during the update (lag of one
                            # update): peer frog 5.9 k -> 8.8 k frames/s, e2e/env-only 0.43 -> 0.67 (v0.19)
  eval_every_frames: 200000
evolution:                  # the fewest robots that make >= 3 generations: 2 initial + 3 x 2 children = 8 robots in
  generations: 3            # 4 rounds of 2 parallel evaluations; <= 25 min on 2 cores needs <= ~6 min per robot
  top_k: 2                  # (gait search + 100 k frames + validation/test/baseline episodes; not measured yet)
  children: 2
  initial_population: 2
  mutation_fraction: 0.5
  inner_frames: 100000
  workers: 2
