# Ablation of the predictive mode's braking-aware components on the adversarial overshoot
# family's untuned range (experiments/studies/adversarial.py, 200 missions), all with DAQP.
base_config: ../paper.yaml
agent: mpc
axes:
  mission: {from: adversarial_test.yaml}
  avoidance:
    - {label: "paper rule (beta=1.0)", mpc: {avoidance: paper, perception_radius_m: 1.0, solver: daqp}}
    - {label: "predictive (full)", mpc: {avoidance: predictive, solver: daqp}}
    - {label: "- terminal braking", mpc: {avoidance: predictive, terminal_braking: false, solver: daqp}}
    - {label: "- speed governor", mpc: {avoidance: predictive, speed_governor: false, solver: daqp}}
    - {label: "- lag model", mpc: {avoidance: predictive, lag_model: false, solver: daqp}}
    - {label: "predictive 0.2 (all three off)", mpc: {avoidance: predictive, terminal_braking: false, speed_governor: false, lag_model: false, solver: daqp}}
