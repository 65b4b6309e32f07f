# ppo_finetune_filtered.yaml with PPO's action std capped at 0.3 (normalized action units). Why:
# the shipped policy's std is 2.4, so the training samples are mostly the action box's corners
# and the filter changed 15 % of them (8 % of the deterministic policy's steps): the changes
# it charged were the exploration noise's, not the policy's. With the cap the samples stay near
# the mean, whose changes are the ones the evaluation sees.
#   python -m experiments.train --config configs/ppo/ppo_finetune_filtered_std.yaml --seeds 0 --out results/safety_filter/ppo_finetune_filtered_std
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
  filter_penalty: 0.5
  validate_filtered: true
  max_action_std: 0.3            # the shipped policy's std is 2.4 (normalized units): its samples are the box's corners
  wall_clock_budget_min: 45
  torch_threads: 2
  adapt_torch_threads: true
  validation_seeds: {start: 200000, count: 256}
  eval_freq_steps: 500000
  checkpoint_freq_steps: 5000000
  tensorboard: false
