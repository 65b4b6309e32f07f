algorithm: PPO
library: stable-baselines3 2.9.2
seed: 1
config_file: results/ppo_tuning/best.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 30000000
  n_steps: 64
  batch_size: 2048
  n_epochs: 8
  learning_rate: lin_0.000376
  gamma: 0.995
  gae_lambda: 0.9
  clip_range: 0.1
  ent_coef: 0.009886719928335275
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
    hold_time_s: 3.0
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
  torch_threads: 1
  validation_seeds: &id002
    start: 200000
    count: 256
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
env:
  random_mission: true
  mission_options: *id001
  initial_position_noise_m: 0.2
  observation: rl
  normalize_actions: true
  dtype: float32
  terminate_on_collision: true
  hold_time_s: 3.0
  config: paper
observation_layout: rl@2
wpmpc_gym_version: 0.4.0
commit: d1ab042c2ded9e8ec73a398e26d63aa5d3fbab50
normalize: true
env_steps: 20230912
wall_time_s: 900.0
env_steps_per_s: 22478.8
time_split_s:
  rollout: 260.8
  update: 605.3
  validation: 21.7
best_validation_success: 0.96875
best_at_steps: 17000192
last_validation_success: 0.9609375
last_validation_collided: 0.0078125
first_at_97_percent: null
validation_seeds: *id002
train_seed_base: 20000000
machine:
  platform: Linux-6.18.44-fc-v2771-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
files:
  model.zip: sha256:af6c9f5d1f2f516ba409a6deb391abb7c0fba3f23dce67011ff0fa6951ac9c15
  vecnormalize.pkl: sha256:aafa0a1875be8d23cfeecc620f251f4ba78245383191811a6d232fcedb20f8db
