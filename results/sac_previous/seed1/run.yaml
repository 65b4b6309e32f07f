algorithm: SAC
library: stable-baselines3 2.9.2
seed: 1
config_file: configs/sac/sac.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 32
  n_timesteps: 10000000
  learning_rate: 0.0003
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.995
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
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
      qf:
      - 128
      - 128
    use_sde: false
  env_kwargs:
    config: paper
    random_mission: true
    mission_options: &id001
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
    reward: &id002
      cross_track: 1.0
      hold: 1.0
wpmpc:
  algorithm: SAC
  wall_clock_budget_min: 10
  torch_threads: 2
  validation_seeds: &id003
    start: 200000
    count: 256
  eval_freq_steps: 200000
  checkpoint_freq_steps: 2000000
  tensorboard: false
env:
  random_mission: true
  mission_options: *id001
  initial_position_noise_m: 0.2
  observation: rl
  normalize_actions: true
  dtype: float32
  terminate_on_collision: true
  hold_time_s: 5.0
  reward: *id002
  config: paper
observation_layout: rl@3
wpmpc_gym_version: 0.5.0
commit: a8c361942bb34c97c7113c598ec6eb11805bd478
normalize: true
env_steps: 1254624
wall_time_s: 600.0
env_steps_per_s: 2091.0
time_split_s:
  rollout: 46.0
  update: 545.9
  validation: 8.0
best_validation_success: 0.01171875
best_at_steps: 1000000
last_validation_success: 0.0
last_validation_collided: 0.00390625
first_at_97_percent: null
validation_seeds: *id003
train_seed_base: 20000000
machine:
  platform: Linux-6.18.44-fc-v2771-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
files:
  last_model.zip: sha256:bf83500a2fc1929fe1b5cbd4b4f513ca0041a84f79887020042afd8b21988eb5
  last_vecnormalize.pkl: sha256:c9974793c716319f93835ff1d5316f4ec308ccde4b4bce97f9673383105fd56b
  model.zip: sha256:a1caced25fcb858c36739b6c1a514d2ca7836ad9e76539babace926f9ff262f6
  vecnormalize.pkl: sha256:b351d0817495413da98dd770ac6fe36118e315a7c5424df6adfe89331c0bca8b
