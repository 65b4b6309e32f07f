# A fresh range of 1,000 random missions (seeds 700000-700999) for the braking-aware predictive
# mode (agents/avoidance.py): fixed before the mode was evaluated, never used for tuning,
# training or selection. Same mission family as the held-out sets.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 700000, count: 1000}
axes:
  mission:
    - {label: random, env: {random_mission: true, initial_position_noise_m: 0.2}}
  avoidance:
    - {label: "predictive", mpc: {avoidance: predictive, solver: daqp}}
    - {label: "predictive 0.2 (no terminal rows, governor, lag)", mpc: {avoidance: predictive, solver: daqp, terminal_braking: false, speed_governor: false, lag_model: false}}
