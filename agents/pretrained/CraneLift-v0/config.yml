CraneLift-v0:
  n_timesteps: 2000000
  policy: MlpPolicy
  n_envs: 2
  normalize:
    norm_obs: true
    norm_reward: true
  n_steps: 1024
  batch_size: 256
  gae_lambda: 0.95
  gamma: 0.995
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: 0.0003
  clip_range: 0.2
  policy_kwargs:
    net_arch:
    - 256
    - 256
    log_std_init: -1.0
  residual:
    base: lift
    scale: 0.5
