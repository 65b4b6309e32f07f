# Ablation of the MPC's predictive avoidance mode (agents/avoidance.py) on the held-out set
# 100000-100099: the full mode, each component removed, the 0.2 mode (the three braking-aware
# components off) and the paper's rule, all with DAQP.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 100000, count: 100}
axes:
  mission:
    - {label: random, env: {random_mission: true, initial_position_noise_m: 0.2}}
  avoidance:
    - {label: "paper rule (beta=1.0)", mpc: {avoidance: paper, perception_radius_m: 1.0, solver: daqp}}
    - {label: "predictive (full)", mpc: {avoidance: predictive, solver: daqp}}
    - {label: "- terminal braking", mpc: {avoidance: predictive, terminal_braking: false, solver: daqp}}
    - {label: "- speed governor", mpc: {avoidance: predictive, speed_governor: false, solver: daqp}}
    - {label: "- lag model", mpc: {avoidance: predictive, lag_model: false, solver: daqp}}
    - {label: "predictive 0.2 (all three off)", mpc: {avoidance: predictive, terminal_braking: false, speed_governor: false, lag_model: false, solver: daqp}}
    - {label: "- per-step planes", mpc: {avoidance: predictive, per_step_planes: false, solver: daqp}}
    - {label: "- speed activation", mpc: {avoidance: predictive, speed_activation: false, solver: daqp}}
    - {label: "- safety margin", mpc: {avoidance: predictive, safety_margin_m: 0.0, solver: daqp}}
    - {label: "- detour", mpc: {avoidance: predictive, detour: false, solver: daqp}}
    - {label: "- face alternatives", mpc: {avoidance: predictive, face_alternatives: false, solver: daqp}}
