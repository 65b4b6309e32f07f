# One scenario of the paper set, for CI: the same pipeline, end to end, in seconds.
base_config: ../paper.yaml
agent: mpc
axes:
  trajectory:
    - label: traj1
      env:
        waypoints_m: [[0, 0, 0], [8, 1, 5], [8, 5, 5], [25, 5, 5]]
        obstacle: {box_min_m: [9.7, 1.8, 4.25], box_max_m: [11.2, 3.3, 5.75]}
  speed:
    - {label: "3.0", env: {reference_speed_m_s: 3.0}}
  avoidance:
    - {label: "beta=1.0", mpc: {perception_radius_m: 1.0}}
  disturbance:
    - {label: "none", env: {disturbance_force_n: [0, 0, 0]}}
  inner_loop:
    - {label: "paper gains", vehicle: {}}
