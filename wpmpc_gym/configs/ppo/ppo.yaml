# PPO comparator: hyperparameters in the RL Zoo format (top-level key: the env id), plus the
# project's own `wpmpc` section (env overrides, budget, validation seeds). Read by
# `python -m experiments.train --config configs/ppo/ppo.yaml`.
WaypointQuad-v0:
  policy: MlpPolicy
  n_envs: 64
  n_timesteps: 30000000          # upper bound; the wall-clock budget below usually ends the run
  n_steps: 128
  batch_size: 4096
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize: true                # VecNormalize on observations and rewards
  normalize_kwargs: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  policy_kwargs: {net_arch: {pi: [128, 128], vf: [128, 128]}, log_std_init: -1.0}
wpmpc:
  base_config: ../paper.yaml     # vehicle and boxes of the paper
  env:                           # training env: random missions of the paper's family
    random_mission: true
    initial_position_noise_m: 0.2
    observation: rl
    normalize_actions: true
    dtype: float32
    terminate_on_collision: true # training only: a collision ends the episode (and is charged)
  # curriculum: stages by fraction of the budget; each sets mission_options of sample_mission
  curriculum:
    - {until: 0.3, mission_options: {corner_fraction: 0.5, leg_offset_m: 0.6}}
    - {until: 1.0, mission_options: {}}
  wall_clock_budget_min: 45
  torch_threads: 1
  validation_seeds: {start: 200000, count: 64}   # disjoint from the held-out 100000-100399
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
