# PPO with the safety filter in the loop (experiments/training/filtered.py): configs/ppo/ppo.yaml
# unchanged but for wpmpc.safety_filter (the filter the run was trained with: the defaults of then,
# before the braking guard, the tube and the heavy fallback slacks, pinned below; agents.safety_filter.FilterConfig)
# and the run length. The filter costs ~0.3 ms per vehicle and step in the env step, so a run
# is ~15x slower per env step than ppo.yaml's; it is measured against ppo.yaml at the same env
# steps: python -m experiments.train --config configs/ppo/ppo.yaml --steps 3000000 (results/safety_filter/).
WaypointQuad-v0:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 3000000           # the run's length (the learning rate decays to 0 over it)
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
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 1000.0}
  policy_kwargs: {net_arch: {pi: [64, 64], vf: [128, 128]}, log_std_init: -1.0}
  env_kwargs:                    # the training env
    config: paper                # vehicle and boxes of the paper (configs/paper.yaml)
    random_mission: true
    mission_options: {p_paper_like: 0.5, speed_m_s: [1.0, 6.0], max_disturbance_n: 0.7}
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
  # curriculum by env steps: the first stage flies more corners with legs close to the cube;
  # after the last stage the env_kwargs' mission_options hold
  curriculum:
    - {until_steps: 3000000, mission_options: {p_paper_like: 0.5, corner_fraction: 0.5, leg_offset_m: 0.6, speed_m_s: [1.0, 5.0], max_disturbance_n: 0.5}}
  wall_clock_budget_min: 40
  safety_filter: {margin_m: 0.0, fallback_slack_weight: null, guard_braking_fraction: 0.0, handover_steps: 0, stall_refusals: 0}
  torch_threads: 2               # the update is ~2/3 of the wall time and the second core idles during it
  adapt_torch_threads: true      # before each update, at most the cores other processes left free (benchmarks_training_busy.md)
  validation_seeds: {start: 200000, count: 256}   # disjoint from every evaluation range
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
