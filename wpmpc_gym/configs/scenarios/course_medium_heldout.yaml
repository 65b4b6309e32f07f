# Held-out courses of the medium tier (wpmpc_gym.courses.sample_course; WaypointQuadCourse-v0):
# seeds 900100-900199, reserved for evaluation (experiments/evaluation/seeds.py). Collisions are
# recorded and flight goes on, as in the other evaluation sets (the course env itself ends an
# episode at a collision). The paper observation holds the 8 nearest obstacles (the MPC avoids
# each in its own row block; a learned policy gets the slots it was trained with); the MPC's
# avoidance mode is given on the command line (experiments/studies/courses.py).
base_config: ../paper.yaml
agent: mpc
seeds: {start: 900100, count: 100}
axes:
  mission:
    - {label: "medium course", env: {course_difficulty: medium, max_obstacles: 16, observed_obstacles: 8, initial_position_noise_m: 0.2}}
