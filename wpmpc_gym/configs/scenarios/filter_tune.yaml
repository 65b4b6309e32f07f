# The safety filter's tuning set (agents.SafetyFilter; experiments/studies/safety_filter.py): 150
# random missions and the same 150 seeds drawn from the paper-like family (|f_d| up to 0.7 N),
# seeds 930000-930149, which no evaluation set, training or validation generator touches. The
# filter's own parameters (FilterConfig) are chosen here, never on the comparison's sets.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 930000, count: 150}
axes:
  mission:
    - {label: random, env: {random_mission: true, initial_position_noise_m: 0.2}}
    - label: paper-like
      env:
        random_mission: true
        initial_position_noise_m: 0.2
        mission_options: {p_paper_like: 1.0, speed_m_s: [1.0, 6.0], max_disturbance_n: 0.7}
