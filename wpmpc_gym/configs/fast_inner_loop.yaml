# Variant: a fast attitude loop (Kp = 400, Kd = 40, J-scaled) so that Assumption 2 (f = f_bar)
# nearly holds. Not the paper's gains: reported beside them in results/.
vehicle:
  attitude_kp_1_s2: 400.0
  attitude_kd_1_s: 40.0
