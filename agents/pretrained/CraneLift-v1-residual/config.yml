# The bundled CraneLift-v1 operator (README.md): train.py's config.yml of the run, with the
# run's env kwargs moved to train_env_kwargs: they were the training distribution (a ground
# failure in every episode, overturn weight 300); the operator is for the standard task.
CraneLift-v1:
  n_timesteps: 700000
  policy: MlpPolicy
  n_envs: 8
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
    log_std_init: -1.5
  residual:
    base: lift
    scale: 1.0
    limited: false
  train_env_kwargs:
    ranges:
      failure_probability: 1.0
    reward_weights:
      overturn: 300
