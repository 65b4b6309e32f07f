algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: configs/ppo/ppo_robust.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 30000000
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
      max_disturbance_n: 1.0
      p_disturbance: 0.5
    vehicle:
      drag_coefficients_n_s_m:
      - 0.1
      - 0.1
      - 0.05
    vehicle_randomization:
      mass_kg:
      - 0.75
      - 1.5
      inertia_kg_m2:
      - 0.8
      - 1.2
      motor_time_constant_s:
      - 1.0
      - 8.0
      thrust_coefficient_n_s2:
      - 0.9
      - 1.1
    wind:
      mean_speed_m_s:
      - 0.0
      - 2.0
      turbulence: moderate
    sensor_noise: nominal
    action_delay_steps: 1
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
  wall_clock_budget_min: 15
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
  safety_filter: null
env:
  random_mission: true
  mission_options:
    p_paper_like: 0.5
    speed_m_s:
    - 1.0
    - 6.0
    max_disturbance_n: 1.0
    p_disturbance: 0.5
  vehicle:
    drag_coefficients_n_s_m:
    - 0.1
    - 0.1
    - 0.05
  vehicle_randomization:
    mass_kg:
    - 0.75
    - 1.5
    inertia_kg_m2:
    - 0.8
    - 1.2
    motor_time_constant_s:
    - 1.0
    - 8.0
    thrust_coefficient_n_s2:
    - 0.9
    - 1.1
  wind:
    mean_speed_m_s:
    - 0.0
    - 2.0
    turbulence: moderate
  sensor_noise: nominal
  action_delay_steps: 1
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
commit: 1e5233414fb3cfc33b3a40078d503566b0e33726
normalize: true
env_steps: 26951936
wall_time_s: 900.0
env_steps_per_s: 29945.8
time_split_s:
  rollout: 503.6
  update: 348.9
  validation: 43.0
best_validation_success: 0.90625
best_at_steps: 21000192
last_validation_success: 0.87890625
last_validation_collided: 0.0390625
first_at_97_percent: null
training_episodes: 108803
training_episodes_collided: 5001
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
    1: 10
    2: 1635
files:
  last_model.zip: sha256:5edb2bc7b54cfad7140d5dde30e9e95a49d964a366afd3145e5181595694a7f3
  last_vecnormalize.pkl: sha256:9db7407fd54fcdd740c7c6bef61b0a1fd38f8726c9b79acb06eeba682154401e
  model.zip: sha256:af86c62c27198de569d24135c7c0217830251aa742994408b516f2a74cb1abe2
  vecnormalize.pkl: sha256:83c0fd5b893942e66b6eb3077b953b35b38f8e6840e307c0d0ab014446ab460a
