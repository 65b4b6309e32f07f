# The safety filter's paper-like tuning set (agents.SafetyFilter): 400 missions of the paper-like
# family (wpmpc_gym/families.py: waypoints 0.1-1 m from a face, cubes past corners, |f_d| up to
# 0.7 N), as in paper_like_heldout.yaml, on seeds 930500-930899, which no evaluation set, training
# or validation generator touches (experiments/evaluation/seeds.py). Why a set of its own: on the
# held-out paper-like set the filter stalls PPO near faces (results/safety_filter/README.md) while
# the tuning set's 150 paper-like missions (filter_tune.yaml) show no stall to tune against; a
# remedy is to be chosen here, never on the held-out set.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 930500, count: 400}
axes:
  mission:
    - label: paper-like
      env:
        random_mission: true
        initial_position_noise_m: 0.2
        mission_options: {p_paper_like: 1.0, speed_m_s: [1.0, 6.0], max_disturbance_n: 0.7}
  avoidance:
    - {label: "beta=1.0", mpc: {perception_radius_m: 1.0}}
