# ppo_finetune_filtered_std.yaml with the filter's changes charged ten times as much (w = 5).
# Why: at w = 0.5 the filtered fine-tunings did not lower the deterministic policy's changed
# steps (validation 8.3-9.1 % against the start's 7.4 %, results/safety_filter/finetune.md): a
# larger price is the next thing to try, fixed before the run.
#   python -m experiments.train --config configs/ppo/ppo_finetune_filtered_w5.yaml --seeds 0 --out results/safety_filter/ppo_finetune_filtered_w5
WaypointQuad-v0:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 2000000
  n_steps: 64
  batch_size: 2048
  n_epochs: 4
  learning_rate: lin_1e-4
  gamma: 0.995
  gae_lambda: 0.9
  clip_range: 0.1
  ent_coef: 0.0099
  target_kl: 0.05
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 1000.0}
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [128, 128]}, log_std_init: -1.0}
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
  algorithm: PPO
  init_from: results/ppo/seed3
  safety_filter: {}
  filter_penalty: 5.0            # ten times ppo_finetune_filtered_std.yaml's
  validate_filtered: true
  max_action_std: 0.3            # the shipped policy's std is 2.4 (normalized units): its samples are the box's corners
  wall_clock_budget_min: 45
  torch_threads: 2
  adapt_torch_threads: true
  validation_seeds: {start: 200000, count: 256}
  eval_freq_steps: 500000
  checkpoint_freq_steps: 5000000
  tensorboard: false
