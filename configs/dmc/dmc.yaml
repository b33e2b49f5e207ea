# `t2r train --dmc DOMAIN-TASK` defaults (applied when no --preset is given): CleanRL's
# ppo_continuous_action settings (2048-sample batches, 10 epochs, lr 3e-4, [64, 64]
# networks, no action repeat) on a batch of 16 copies of the task stepped by EnvPool's C++ threads,
# so a suite task trains at a usable speed on 2 cores.
dmc:
  n_envs: 16
  threads: 0
  frame_skip: 1
ppo:
  hidden: [64, 64]
  activation: tanh
  steps_per_env: 128
  epochs: 10
  minibatches: 8
  lr: 3.0e-4
  lr_schedule: fixed
  entropy_coeff: 0.0
  critic_coeff: 0.5
  gamma: 0.99
  lmbda: 0.95
  init_log_std: 0.0
  value_clip: 0.2
  threads: 1
