# The trial of layout rl@4 without the observation normalization (norm_obs false) on medium courses:
# configs/ppo/ppo_courses_rl4_trial.yaml with norm_obs false and a 6-minute budget:
#   python -m experiments.train --config configs/ppo/ppo_courses_rl4_trial_nonorm.yaml --seeds 0 --out runs/rl4_nonorm
# results/courses/rl4_trials/ holds its progress beside the same trial of rl@3.
WaypointQuad-v0:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 30000000          # upper bound; the wall-clock budget below usually ends the run
  n_steps: 64
  batch_size: 2048
  n_epochs: 4
  learning_rate: lin_3.76e-4     # linear decay to 0 over n_timesteps
  gamma: 0.995
  gae_lambda: 0.9
  clip_range: 0.1
  ent_coef: 0.0099               # keeps the policy's std from collapsing (0.2-trained runs: 0.05)
  target_kl: 0.05
  vf_coef: 0.5
  max_grad_norm: 0.5
  # VecNormalize: the reward clip is far above any step reward, so that a collision's penalty is
  # seen at its size (the default 10 made crashing cheaper than freezing; wpmpc_gym/reward.py)
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 1000.0}
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [128, 128]}, log_std_init: -1.0}
  env_kwargs:                    # the training env
    config: paper                # vehicle and boxes of the paper (configs/paper.yaml)
    course_difficulty: medium      # a certified course at every reset (wpmpc_gym/courses.py)
    max_obstacles: 16
    observed_obstacles: 4          # rl@4
    initial_position_noise_m: 0.2
    observation: rl
    normalize_actions: true
    dtype: float32
    terminate_on_collision: true # training only: a collision ends the episode (and is charged)
    hold_time_s: 5.0             # training only: end (truncated, bootstrapped) 5 s after the last waypoint
    # reward weights above the env's defaults (wpmpc_gym/reward.py): cross-track 1.0 per m (0.2) and
    # hold 1.0 (0.5), so that following the leg and settling at w(q) pay as much as the time term
    reward: {cross_track: 1.0, hold: 1.0}
wpmpc:
  algorithm: PPO
  wall_clock_budget_min: 6
  torch_threads: 2               # the update is ~2/3 of the wall time and the second core idles during it
  adapt_torch_threads: true      # before each update, at most the cores other processes left free (benchmarks_training_busy.md)
  validation_seeds: {start: 910000, count: 256}   # the course validation range (experiments/evaluation/seeds.py)
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
