algorithm: SAC
library: stable-baselines3 2.9.2
seed: 0
config_file: configs/sac/sac.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 8
  n_timesteps: 3000000
  learning_rate: 0.0003
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.98
  train_freq: 1
  gradient_steps: 8
  ent_coef: auto
  normalize:
    norm_obs: true
    norm_reward: false
    clip_obs: 10.0
  policy_kwargs:
    net_arch:
    - 128
    - 128
    use_sde: false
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
      termination_discount: 0.98
      scale: 0.1
wpmpc:
  algorithm: SAC
  curriculum:
  - until_steps: 200000
    mission_options:
      p_paper_like: 0.5
      corner_fraction: 0.5
      leg_offset_m: 0.6
      speed_m_s:
      - 1.0
      - 5.0
      max_disturbance_n: 0.5
  wall_clock_budget_min: 60
  torch_threads: 1
  adapt_torch_threads: false
  validation_seeds:
    start: 200000
    count: 256
  eval_freq_steps: 50000
  checkpoint_freq_steps: 1000000000000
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
    termination_discount: 0.98
    scale: 0.1
  config: paper
observation_layout: rl@3
wpmpc_gym_version: 0.5.0
commit: 38863504aa806318e1444cdfeac04d7bf70dae02
normalize: true
env_steps: 80000
wall_time_s: 604.3
env_steps_per_s: 132.4
time_split_s:
  rollout: 12.5
  update: 589.4
  validation: 2.4
best_validation_success: 0.0
best_at_steps: 80000
last_validation_success: 0.0
last_validation_collided: 0.0234375
first_at_97_percent: null
training_episodes: 492
training_episodes_collided: 8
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
  torch_threads: 1
files:
  last_model.zip: sha256:ded34b809dfe7194f2c1b08a3ea99d749acfb552badbb9e7716958d10b6264d9
  last_vecnormalize.pkl: sha256:0ca17ed2d2a1d912dc2fffe1cc619eb8d60e473800939906c95209a3a48933a1
  model.zip: sha256:ded34b809dfe7194f2c1b08a3ea99d749acfb552badbb9e7716958d10b6264d9
  vecnormalize.pkl: sha256:0ca17ed2d2a1d912dc2fffe1cc619eb8d60e473800939906c95209a3a48933a1
