# Held-out random missions (the random family of random_heldout.yaml) whose obstacle is always a
# box turned 20-60 degrees about z (obstacle kind turned_box), placed near a leg more often than in
# the random family (leg_offset_m 0.3 instead of 1.0): seeds 920000-920099, reserved for
# evaluation (experiments/evaluation/seeds.py). Learned agents trained on axis-aligned boxes are
# judged on a shape they never saw; the MPC reads the planes whatever their orientation.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 920000, count: 100}
axes:
  mission:
    - {label: "random, turned box", env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {obstacle_kind: turned_box, p_obstacle: 1.0, leg_offset_m: 0.3}}}
