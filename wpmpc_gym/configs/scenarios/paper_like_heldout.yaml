# 300 held-out missions of the paper-like family (wpmpc_gym/families.py: axis-aligned and vertical
# legs, cubes past corners, waypoints 0.1-1 m from a face, rotated and chamfered boxes, v_ref
# 1-6 m/s, |f_d| up to 0.7 N), seeds 810000-810299: the family the learned agents train on, at
# seeds no training or validation generator touches.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 810000, count: 300}
axes:
  mission:
    - label: paper-like
      env:
        random_mission: true
        initial_position_noise_m: 0.2
        mission_options: {p_paper_like: 1.0, speed_m_s: [1.0, 6.0], max_disturbance_n: 0.7}
  avoidance:
    - {label: "beta=1.0", mpc: {perception_radius_m: 1.0}}
