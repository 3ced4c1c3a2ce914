# TD3 hyperparameters keyed by env id (rl-baselines3-zoo layout, plain maps).
# Starting points: rl-baselines3-zoo hyperparams/td3.yml MuJoCo entries (normal action noise
# sigma 0.1, learning_starts 10000); not tuned on the crane envs yet.
CraneRecover-v0: &cranerecover
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}
  learning_starts: 10000
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.99
  learning_rate: 0.001
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: {net_arch: [400, 300]}
CraneLift-v0: &cranelift
  n_timesteps: 1000000
  policy: MlpPolicy
  n_envs: 1
  normalize: {norm_obs: true, norm_reward: false}
  learning_starts: 10000
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.995
  learning_rate: 0.001
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: {net_arch: [400, 300]}
# v1 (the tasks of issue 14) starts from the same hyperparameters
CraneRecover-v1: *cranerecover
# v1 (the tasks of issue 14) starts from the same hyperparameters
CraneLift-v1: *cranelift
