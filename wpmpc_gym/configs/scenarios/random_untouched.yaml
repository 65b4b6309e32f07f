# A second held-out range, fixed before the predictive avoidance mode was tuned and never used
# to tune it (nor to select a learned policy): seeds 100100-100299.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 100100, count: 200}
axes:
  mission:
    - {label: random, env: {random_mission: true, initial_position_noise_m: 0.2}}
  avoidance:
    - {label: "beta=1.0", mpc: {perception_radius_m: 1.0}}
