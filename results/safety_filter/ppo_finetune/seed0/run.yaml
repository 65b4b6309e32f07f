algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: configs/ppo/ppo_finetune.yaml
hyperparameters:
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
  curriculum: []
  wall_clock_budget_min: 45
  torch_threads: 2
  adapt_torch_threads: true
  validation_seeds:
    start: 200000
    count: 256
  eval_freq_steps: 500000
  checkpoint_freq_steps: 5000000
  tensorboard: false
  max_action_std: null
  privileged_critic: false
  pipelined: false
  replay_failures: null
  safety_filter: null
  filter_penalty: null
  validate_filtered: false
  init_from: results/ppo/seed3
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
commit: 1b78e3441285819caa902e5c838a1697ba792553
normalize: true
env_steps: 2015232
wall_time_s: 117.8
env_steps_per_s: 17103.9
time_split_s:
  rollout: 56.8
  update: 48.1
  validation: 11.1
best_validation_success: 0.9921875
best_at_steps: 1500160
last_validation_success: 0.98828125
last_validation_collided: 0.0078125
first_at_97_percent:
  env_steps: 256
  wall_min: 0.06
training_episodes: 11671
training_episodes_collided: 97
validation_seeds:
  start: 200000
  count: 256
train_seed_base: 10000000
machine:
  platform: Linux-7.3.0-fc-v793-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
  updates_by_torch_threads:
    2: 123
started_from:
  run: results/ppo/seed3
  env_steps: 25469184
  commit: a8c361942bb34c97c7113c598ec6eb11805bd478
files:
  last_model.zip: sha256:ca6e86911e837a3626f4d17cbcc83540e5d68669a8eaab4904ddf1387c9d6dd8
  last_vecnormalize.pkl: sha256:a2f001942ce0ab24d875ccc722b82d8536a83057afc38458705d24082fe8cd5d
  model.zip: sha256:e26e9d976fd57f1d7f7a9f308ed31693a74fcecda967a821ee0f2e15e92f5040
  vecnormalize.pkl: sha256:f2ceebcf249c439481de5bdd720949975c8cbb2655c16e1b7a20fbfb19f6e35f
