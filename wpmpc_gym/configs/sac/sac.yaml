# SAC comparator: an RL Zoo hyperparameter file, loaded unchanged by
#   python -m rl_zoo3.train --algo sac --env WaypointQuad-v0 --gym-packages wpmpc_gym -conf configs/sac/sac.yaml
# and by `python -m experiments.train --config configs/sac/sac.yaml` (which reads `wpmpc` too).
# The training env is PPO's (configs/ppo/ppo.yaml) except for two reward fields an off-policy
# critic needs (results/sac/README.md): a fixed scale instead of running normalization, and the
# termination charge discounted by gamma. gamma and learning_starts: the search in
# results/sac_tuning/ (python -m experiments.tune --config configs/sac/sac.yaml --trials 4
# --steps 80000 --workers 2; the best of 4 by validation return at 80 k steps, every success 0);
# n_steps: two trials beside it (n = 3, 5; results/sac_tuning/README.md).
WaypointQuad-v0:
  policy: MlpPolicy
  n_envs: 8
  n_timesteps: 3000000           # upper bound; the wall-clock budget ends the run
  learning_rate: 3.0e-4
  buffer_size: 1000000
  learning_starts: 30000
  batch_size: 256
  tau: 0.005
  gamma: 0.98
  n_steps: 5                     # 5-step returns (SB3's NStepReplayBuffer): -1,630 at 80 k steps against -1,806 with 1
  train_freq: 1                  # every vector step (8 env steps) ...
  gradient_steps: 8              # ... 8 gradient steps: one per transition (SB3 counts train_freq per vector step)
  ent_coef: auto
  # observations normalized (replayed observations with the current statistics); rewards not:
  # their scale is fixed by reward.scale below
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  # 128 x 128 (PPO's critic): 1.9x the gradient steps per second of 256 x 256 at one torch thread
  # (147 against 76, results/benchmarks_offpolicy.md)
  policy_kwargs: {net_arch: [128, 128]}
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
    # PPO's weights; scale 0.1 puts a success at 10 and a step's costs below 0.6; the termination
    # charge as the discounted bound over the steps left, gamma's own (at most 6 / (1 - 0.98) x 0.1
    # = 30, not a one-step -240)
    reward: {cross_track: 1.0, hold: 1.0, termination_discount: 0.98, scale: 0.1}
wpmpc:
  algorithm: SAC
  curriculum:                    # PPO's first stage, shortened in proportion to the run
    - {until_steps: 200000, mission_options: {p_paper_like: 0.5, corner_fraction: 0.5, leg_offset_m: 0.6, speed_m_s: [1.0, 5.0], max_disturbance_n: 0.5}}
  wall_clock_budget_min: 80         # the shipped seeds ran three side by side on 2 cores: ~53 min of one core each
  torch_threads: 2
  adapt_torch_threads: true
  validation_seeds: {start: 200000, count: 256}
  eval_freq_steps: 50000
  checkpoint_freq_steps: 200000
  tensorboard: false
