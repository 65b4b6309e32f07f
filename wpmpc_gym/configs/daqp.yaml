# The paper's MPC solved with DAQP (dense active set) instead of OSQP.
mpc:
  solver: daqp
