# The safety filter's course tuning set (agents.SafetyFilter; experiments/studies/safety_filter.py
# --grid courses, --grid fallback): hard-tier courses (wpmpc_gym.courses.sample_course) on seeds 930300-930499,
# which no evaluation set, training or validation generator touches (experiments/evaluation/seeds.py).
# Why a set of its own: the filter's other tuning sets hold one box each, and on the held-out hard
# courses the filter made the course policy collide 9 times in 100 where it alone collided once
# (results/safety_filter/README.md); the filter's variants are told apart here, never there.
# As in course_hard_heldout.yaml: the paper observation holds the 8 nearest obstacles, collisions
# are recorded and flight goes on.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 930300, count: 200}
axes:
  mission:
    - {label: "hard course", env: {course_difficulty: hard, max_obstacles: 16, observed_obstacles: 8, initial_position_noise_m: 0.2}}
