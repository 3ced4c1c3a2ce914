# A Ray Tune sweep of SB3 PPO on CraneRecover-v0 (train.py --sweep FILE.yml; agents.sweep).
# Tiny on purpose (the tests run it on a 2-CPU local Ray): raise timesteps, eval_episodes and
# the seeds for a real search, e.g. timesteps 500000, eval_freq 25000, eval_episodes 20, seeds [0, 1, 2].
name: sweep_ppo_recover
env: CraneRecover-v0
algo: ppo
timesteps: 512          # env steps per trial
seeds: [0, 1]           # every variant runs on every seed: its score is the mean, with the spread
n_envs: 1               # envs per trial (and CPUs per trial)
eval_freq: 256          # model-selection evaluations (seeds from 10 000) every 256 env steps
eval_episodes: 1
checkpoint_freq: 256    # an interrupted trial resumes from its latest checkpoint
search: grid            # or random: num_samples draws of the hyperparams below
num_samples: 2
sample_seed: 0
hyperparams:            # searched (grid: lists; random: lists or {loguniform|uniform|randint: [lo, hi]})
  learning_rate: [0.0003, 0.001]
fixed:                  # every trial (the rest from hyperparams/ppo.yml)
  n_steps: 128
  batch_size: 64
  n_epochs: 2
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}
# scheduler: {asha: {grace_period: 256, reduction_factor: 2}}   # early stopping on eval_reward
max_concurrent: 2
