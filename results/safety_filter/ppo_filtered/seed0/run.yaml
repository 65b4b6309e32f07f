algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: configs/ppo/ppo_filtered.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 3000000
  n_steps: 64
  batch_size: 2048
  n_epochs: 4
  learning_rate: lin_3.76e-4
  gamma: 0.995
  gae_lambda: 0.9
  clip_range: 0.1
  ent_coef: 0.0099
  target_kl: 0.05
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 1000.0
  policy_kwargs:
    net_arch:
      pi:
      - 64
      - 64
      vf:
      - 128
      - 128
    log_std_init: -1.0
  env_kwargs:
    config: paper
    random_mission: true
    mission_options:
      p_paper_like: 0.5
      speed_m_s:
      - 1.0
      - 6.0
      max_disturbance_n: 0.7
    initial_position_noise_m: 0.2
    observation: rl
    normalize_actions: true
    dtype: float32
    terminate_on_collision: true
    hold_time_s: 5.0
    reward:
      cross_track: 1.0
      hold: 1.0
wpmpc:
  algorithm: PPO
  curriculum:
  - until_steps: 3000000
    mission_options:
      p_paper_like: 0.5
      corner_fraction: 0.5
      leg_offset_m: 0.6
      speed_m_s:
      - 1.0
      - 5.0
      max_disturbance_n: 0.5
  wall_clock_budget_min: 40
  torch_threads: 2
  adapt_torch_threads: true
  validation_seeds:
    start: 200000
    count: 256
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
  max_action_std: null
  privileged_critic: false
  pipelined: false
  replay_failures: null
  safety_filter: {}
env:
  random_mission: true
  mission_options:
    p_paper_like: 0.5
    speed_m_s:
    - 1.0
    - 6.0
    max_disturbance_n: 0.7
  initial_position_noise_m: 0.2
  observation: rl
  normalize_actions: true
  dtype: float32
  terminate_on_collision: true
  hold_time_s: 5.0
  reward:
    cross_track: 1.0
    hold: 1.0
  config: paper
observation_layout: rl@3
wpmpc_gym_version: 0.5.0
commit: aecf31f8ff3d0a046bc0bb972df6caa2e1c6e427
normalize: true
env_steps: 3014656
wall_time_s: 1152.2
env_steps_per_s: 2616.5
time_split_s:
  rollout: 1099.1
  update: 41.0
  validation: 9.3
best_validation_success: 0.00390625
best_at_steps: 1000192
last_validation_success: 0.0
last_validation_collided: 0.03515625
first_at_97_percent: null
training_episodes: 14484
training_episodes_collided: 29
validation_seeds:
  start: 200000
  count: 256
train_seed_base: 10000000
machine:
  platform: Linux-6.18.44-fc-v2836-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
  updates_by_torch_threads:
    1: 15
    2: 169
safety_filter:
  steps: 3014656
  interventions: 199021
files:
  last_model.zip: sha256:bb3883345396222dc3d6a875dd7b396cc72f44f89d3ef3fddc310b484298c6d8
  last_vecnormalize.pkl: sha256:223e34763708fb6e343fb17772d2727ec599c53075601c01e4d6ece121143653
  model.zip: sha256:5bd757bb35db8438fc4370a82d0a64b5f031c71dfaf770ba0507098cb7ff58df
  vecnormalize.pkl: sha256:b310198d20eea2e1124baf4341d990eaac4e72d75526006b48ad1e019330ba8c
