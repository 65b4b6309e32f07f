# The paper's two trajectories at v_ref = 3, 4, 5 m/s, without disturbance and with the 0.5 N
# variant, paper gains: the cells on which every agent (MPC, PPO, baselines) is compared.
base_config: ../paper.yaml
agent: mpc
axes:
  trajectory: {from: paper.yaml}   # the same axis as the paper grid (one place holds the data)
  speed:
    - {label: "3.0", env: {reference_speed_m_s: 3.0}}
    - {label: "4.0", env: {reference_speed_m_s: 4.0}}
    - {label: "5.0", env: {reference_speed_m_s: 5.0}}
  disturbance:
    - {label: "none", env: {disturbance_force_n: [0, 0, 0]}}
    - {label: "fd=(0.5,0,0) [variant]", env: {disturbance_force_n: [0.5, 0, 0]}}
