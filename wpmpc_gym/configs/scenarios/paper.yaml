# The paper's evaluation (Section 4.2, Figures 2-3), as a grid: every combination of one item
# per axis is a scenario. Items override the base config's `env`, `vehicle` and `mpc` sections.
base_config: ../paper.yaml
agent: mpc
axes:
  trajectory:
    - label: traj1
      env:
        waypoints_m: [[0, 0, 0], [8, 1, 5], [8, 5, 5], [25, 5, 5]]
        obstacle: {box_min_m: [9.7, 1.8, 4.25], box_max_m: [11.2, 3.3, 5.75]}
    - label: traj2
      env:
        waypoints_m: [[9, 8, 16], [12, 11, 16], [12, 11, 10.5], [20, 11, 10.5]]
        obstacle: {box_min_m: [11.2, 10.25, 8.8], box_max_m: [12.7, 11.75, 10.3]}
  speed:
    - {label: "3.0", env: {reference_speed_m_s: 3.0}}
    - {label: "4.0", env: {reference_speed_m_s: 4.0}}
    - {label: "5.0", env: {reference_speed_m_s: 5.0}}
  avoidance:
    - {label: "without deviation", mpc: {obstacle_avoidance: false}}
    - {label: "beta=0.1", mpc: {perception_radius_m: 0.1}}
    - {label: "beta=0.5", mpc: {perception_radius_m: 0.5}}
    - {label: "beta=1.0", mpc: {perception_radius_m: 1.0}}
    - {label: "predictive [this project]", mpc: {avoidance: predictive}}   # agents/avoidance.py
  disturbance:
    - {label: "none", env: {disturbance_force_n: [0, 0, 0]}}
    - {label: "fd=(1,0,0)", env: {disturbance_force_n: [1, 0, 0]}}            # the paper's
    - {label: "fd=(0.5,0,0) [variant]", env: {disturbance_force_n: [0.5, 0, 0]}}  # within authority
  inner_loop:
    - {label: "paper gains", vehicle: {}}
    - {label: "fast [variant]", vehicle: {attitude_kp_1_s2: 400.0, attitude_kd_1_s: 40.0}}
