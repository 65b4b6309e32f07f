# The safety filter's stress tuning set (agents.SafetyFilter; experiments/studies/safety_filter.py):
# random missions (the robustness grid's family: the family's own push off) flown with one
# real-world perturbation each, the cells of the robustness grid where the filter collided most,
# on seeds 930200-930239, which no evaluation set, training or validation generator touches
# (experiments/evaluation/seeds.py). The unperturbed tuning set (filter_tune.yaml) holds too few
# collisions (0-4 of 300 per variant) to tell the filter's variants apart; this set has them.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 930200, count: 40}
axes:
  cell:
    - {label: "delay 1 step", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, action_delay_steps: 1}}
    - {label: "delay 2 steps", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, action_delay_steps: 2}}
    - {label: "noise nominal", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, sensor_noise: nominal}}
    - {label: "mass x1.25", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, vehicle_randomization: {mass_kg: [1.25, 1.25]}}}
    - {label: "push 0.5 N", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, push_force_n: 0.5}}
