# PPO hyperparameters keyed by env id (rl-baselines3-zoo layout, plain maps).
# Starting points: rl-baselines3-zoo hyperparams/ppo.yml for continuous-control envs with
# VecNormalize (e.g. BipedalWalker-v3 / MuJoCo entries); not tuned on the crane envs yet.
# train.py runs n_envs in the batched env (on as many threads as it may use CPUs); with
# --vec-env subproc it caps n_envs at those CPUs unless --n-envs (or --hyperparams n_envs:N) says.
CraneRecover-v0: &cranerecover
  n_timesteps: 2000000
  policy: MlpPolicy
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: true}
  n_steps: 512          # 8 x 512 = 4096 steps per update (~14 Recover episodes of 300 steps)
  batch_size: 128
  gae_lambda: 0.95
  gamma: 0.99           # horizon ~100 steps = 10 s, the time scale of a tip-over
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: 0.0003
  clip_range: 0.2
  policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
CraneLift-v0: &cranelift
  n_timesteps: 3000000
  policy: MlpPolicy
  n_envs: 8
  normalize: {norm_obs: true, norm_reward: true}
  n_steps: 1024
  batch_size: 256
  gae_lambda: 0.95
  gamma: 0.995          # 600-step episodes: a longer horizon than Recover
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: 0.0003
  clip_range: 0.2
  policy_kwargs: {net_arch: [256, 256], log_std_init: -1.0}
# v1 (the tasks of issue 14) starts from the same hyperparameters
CraneRecover-v1:
  <<: *cranerecover
  # the release lever acts past 0.5 at v1: with std 0.135 a step releases by noise with p ~ 1e-4,
  # so exploration sees episodes that keep the load (at std 0.37 every episode released at once)
  policy_kwargs: {net_arch: [256, 256], log_std_init: -2.0}
# v1 (the tasks of issue 14) starts from the same hyperparameters
CraneLift-v1: *cranelift
