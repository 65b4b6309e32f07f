# The robustness grid (issue 33): random missions (the random_heldout family, seeds 940000-940099,
# reserved in experiments/evaluation/seeds.py) flown in the nominal world and with one real-world
# perturbation at a time, plus two combined corners. The mission family's own random push is off
# (p_disturbance 0) so that the push axis is the only constant force; every cell flies the same
# 100 missions and starts (the realism draws come after them), so cells compare pairwise.
#   python -m experiments.studies.robustness            (every agent, the curves and the table)
#   python -m experiments.evaluate --scenarios robustness --mpc avoidance=predictive
# Drag where the air is on: configs/realism.yaml's 0.1 / 0.1 / 0.05 N s/m (why there).
base_config: ../paper.yaml
seeds: {start: 940000, count: 100}
axes:
  cell:
    - {label: nominal, env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}}}
    - {label: "mass x0.75", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, vehicle_randomization: {mass_kg: [0.75, 0.75]}}}
    - {label: "mass x1.25", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, vehicle_randomization: {mass_kg: [1.25, 1.25]}}}
    - {label: "mass x1.5", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, vehicle_randomization: {mass_kg: [1.5, 1.5]}}}
    - {label: "motor tau x4", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, vehicle_randomization: {motor_time_constant_s: [4.0, 4.0]}}}
    - {label: "motor tau x8", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, vehicle_randomization: {motor_time_constant_s: [8.0, 8.0]}}}
    - {label: "push 0.5 N", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, push_force_n: 0.5}}
    - {label: "push 1.0 N", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, push_force_n: 1.0}}
    - {label: "drag, still air", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}}, vehicle: {drag_coefficients_n_s_m: [0.1, 0.1, 0.05]}}
    - {label: "turbulence light", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, wind: {turbulence: light}}, vehicle: {drag_coefficients_n_s_m: [0.1, 0.1, 0.05]}}
    - {label: "turbulence moderate", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, wind: {turbulence: moderate}}, vehicle: {drag_coefficients_n_s_m: [0.1, 0.1, 0.05]}}
    - {label: "turbulence severe", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, wind: {turbulence: severe}}, vehicle: {drag_coefficients_n_s_m: [0.1, 0.1, 0.05]}}
    - {label: "noise nominal", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, sensor_noise: nominal}}
    - {label: "noise x2", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, sensor_noise: {scale: 2.0}}}
    - {label: "delay 1 step", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, action_delay_steps: 1}}
    - {label: "delay 2 steps", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, action_delay_steps: 2}}
    - {label: "corner: mass x1.25 + push 1.0 N", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, vehicle_randomization: {mass_kg: [1.25, 1.25]}, push_force_n: 1.0}}
    - {label: "corner: the target's limits at once", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_disturbance: 0.0}, vehicle_randomization: {mass_kg: [1.25, 1.25], motor_time_constant_s: [4.0, 4.0]}, push_force_n: 1.0, wind: {turbulence: moderate}, sensor_noise: nominal, action_delay_steps: 1}, vehicle: {drag_coefficients_n_s_m: [0.1, 0.1, 0.05]}}
