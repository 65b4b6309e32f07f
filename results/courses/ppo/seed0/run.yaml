algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: configs/ppo/ppo_courses.yaml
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
    course_difficulty: medium
    max_obstacles: 16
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
  curriculum: []
  wall_clock_budget_min: 15
  torch_threads: 2
  adapt_torch_threads: true
  validation_seeds:
    start: 910000
    count: 256
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
  max_action_std: null
  privileged_critic: false
  pipelined: false
  replay_failures: null
env:
  course_difficulty: medium
  max_obstacles: 16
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
commit: 99689e41950dd69d36a0206add7f379ebeda8a76
normalize: true
env_steps: 14253056
wall_time_s: 900.0
env_steps_per_s: 15836.5
time_split_s:
  rollout: 652.5
  update: 167.0
  validation: 73.9
best_validation_success: 0.98046875
best_at_steps: 11000064
last_validation_success: 0.9609375
last_validation_collided: 0.02734375
first_at_97_percent:
  env_steps: 11000064
  wall_min: 11.07
validation_seeds:
  start: 910000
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
    2: 869
files:
  last_model.zip: sha256:9b5c374708b7dd5ffb5c84a915930d190b571610f4ddef2d2fc248f42084c1c0
  last_vecnormalize.pkl: sha256:1dbdf6cee83e6ac62ffdaef55998bddb576a1b1f7c39e9b198cd238ee6378c75
  model.zip: sha256:a1e8688017395ce7eaa4042af1f33005ca7f3a1754e0609abcf1a9789894b580
  vecnormalize.pkl: sha256:1ebb23c9782f900c2f37e599653f9b939205bfe0a3c4210d3145b13b46431585
