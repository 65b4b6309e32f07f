# SAC comparator: an RL Zoo hyperparameter file, loaded unchanged by
#   python -m rl_zoo3.train --algo sac --env WaypointQuad-v0 --gym-packages wpmpc_gym -conf configs/sac/sac.yaml
# and by `python -m experiments.train --config configs/sac/sac.yaml` (which reads `wpmpc` too).
# The same training env and conventions as PPO (configs/ppo/ppo.yaml).
WaypointQuad-v0:
  policy: MlpPolicy
  n_envs: 32
  n_timesteps: 10000000          # upper bound; the wall-clock budget ends the run
  learning_rate: 3.0e-4
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.995                   # PPO's
  train_freq: 1                  # every vector step (32 env steps) ...
  gradient_steps: 2              # ... 2 gradient steps (update-bound)
  ent_coef: auto
  # PPO's normalization: SB3's off-policy algorithms store raw rewards and normalize them at
  # sampling time with the current statistics
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 1000.0}
  # PPO's network sizes (the 0.4 runs' 256x256 spent 91 % of their 10 minutes in updates)
  policy_kwargs: {net_arch: {pi: [64, 64], qf: [128, 128]}}
  env_kwargs:
    config: paper
    random_mission: true
    mission_options: {p_paper_like: 0.5, speed_m_s: [1.0, 6.0], max_disturbance_n: 0.7}
    initial_position_noise_m: 0.2
    observation: rl
    normalize_actions: true
    dtype: float32
    terminate_on_collision: true
    hold_time_s: 5.0
    reward: {cross_track: 1.0, hold: 1.0}
wpmpc:
  algorithm: SAC
  wall_clock_budget_min: 10          # PPO's budget
  torch_threads: 2
  adapt_torch_threads: true      # before each update, at most the cores other processes left free
  validation_seeds: {start: 200000, count: 256}
  eval_freq_steps: 200000
  checkpoint_freq_steps: 2000000
  tensorboard: false
