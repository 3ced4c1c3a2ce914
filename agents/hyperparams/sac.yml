# SAC hyperparameters keyed by env id (rl-baselines3-zoo layout, plain maps).
# Starting points: rl-baselines3-zoo hyperparams/sac.yml defaults for MuJoCo-like tasks
# (learning_starts 10000, buffer 1e6, batch 256, tau 0.005); not tuned on the crane envs yet.
CraneRecover-v0: &cranerecover
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}
  learning_starts: 10000
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  learning_rate: 0.0003
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: {net_arch: [256, 256]}
CraneLift-v0: &cranelift
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}
  learning_starts: 10000
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.995
  tau: 0.005
  learning_rate: 0.0003
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: {net_arch: [256, 256]}
# v1 (the tasks of issue 14) starts from the same hyperparameters
CraneRecover-v1: *cranerecover
# v1 (the tasks of issue 14) starts from the same hyperparameters
CraneLift-v1: *cranelift
