CraneRecover-v1:
  n_timesteps: 1500000
  policy: MlpPolicy
  n_envs: 8
  normalize:
    norm_obs: true
    norm_reward: true
  n_steps: 512
  batch_size: 128
  gae_lambda: 0.95
  gamma: 0.99
  n_epochs: 5
  ent_coef: 0.0
  learning_rate: 0.0001
  clip_range: 0.2
  policy_kwargs:
    net_arch:
    - 256
    - 256
    log_std_init: -2.0
  target_kl: 0.03
