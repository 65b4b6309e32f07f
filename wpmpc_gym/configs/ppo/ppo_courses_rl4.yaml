# PPO on courses observing the four nearest obstacles (layout rl@4), a curriculum medium -> hard:
#   python -m experiments.train --config configs/ppo/ppo_courses_rl4.yaml --seeds 0 --out results/courses/ppo_rl4
# The course file (configs/ppo/ppo_courses.yaml) with three changes, each for a measured reason:
# - norm_obs false: rl@4 with VecNormalize's observation normalization did not learn medium courses
#   (validation success 0.012 after 14 M steps, results/courses/rl4_trials/); without it 0.69 at
#   5 M steps (rl@3 with it: 0.44-0.91). The rl features are scaled to order one by construction
#   (wpmpc_gym/observation.py), so the running normalization is not needed.
# - a curriculum: medium courses for 8 M steps, then hard ones (the validation set: hard courses).
# - max_action_std 1.5: the shipped entropy bonus raised the std to 4.7 in the 30-minute rl@3
#   curriculum run, which then drifted (results/courses/README.md).
# The schedule is set by env steps (40 M: a 24 M run ended with validation still rising; 82 minutes
# here), not by the wall clock, so that a busy machine slows the run without changing it; the
# budget is a cap.
WaypointQuad-v0:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 40000000
  n_steps: 64
  batch_size: 2048
  n_epochs: 4
  learning_rate: lin_3.76e-4     # linear decay to 0 over n_timesteps
  gamma: 0.995
  gae_lambda: 0.9
  clip_range: 0.1
  ent_coef: 0.0099
  target_kl: 0.05
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize: {norm_obs: false, norm_reward: true, clip_obs: 10.0, clip_reward: 1000.0}
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [128, 128]}, log_std_init: -1.0}
  env_kwargs:                    # the training env
    config: paper                # vehicle and boxes of the paper (configs/paper.yaml)
    course_difficulty: hard      # the curriculum's last tier (wpmpc_gym/courses.py)
    max_obstacles: 16
    observed_obstacles: 4        # rl@4
    initial_position_noise_m: 0.2
    observation: rl
    normalize_actions: true
    dtype: float32
    terminate_on_collision: true # training only: a collision ends the episode (and is charged)
    hold_time_s: 5.0             # training only: end (truncated, bootstrapped) 5 s after the last waypoint
    reward: {cross_track: 1.0, hold: 1.0}
wpmpc:
  algorithm: PPO
  wall_clock_budget_min: 100
  curriculum:
    - {until_steps: 8000000, course_difficulty: medium}
  max_action_std: 1.5
  torch_threads: 2
  adapt_torch_threads: true
  validation_seeds: {start: 910000, count: 256}   # the course validation range (experiments/evaluation/seeds.py)
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
