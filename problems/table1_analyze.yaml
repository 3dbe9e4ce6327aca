# One impact on the paper's Table 1 robot, analysed with `preimpact analyze`.
# The links are normal to each other (q = [-90, 90] deg, the paper's Sec. 6.2
# configuration); link 2 is struck normally at the tip, 1 N s. Try
# `--at cop` (zero reaction at both joints), `--joints ic2`, `--angle-deg 70`.
robot: table1_planar.yaml
impact:
  x_b: 0.0                 # m, base CM
  y_b: 0.0                 # m
  theta_b_deg: 0.0         # deg, base attitude
  q_deg: [-90.0, 90.0]     # deg, joint angles q_1, q_2
  base_velocity: [0.0, 0.0]  # m/s, pre-impact (the impulse response does not depend on it)
  base_rate_deg: 0.0       # deg/s
  rates_deg: [0.0, 0.0]    # deg/s
  link: 2                  # impacted link (1-based; default: the last)
  at: tip                  # m from the link's joint along its axis, cop, tip, or [x, y] in the link frame
  angle_deg: 90.0          # phi from link 2's joint-to-CM line, counter-clockwise (90: normal)
  impulse: 1.0             # N s (or force: N with duration: s)
  duration: 0.01           # s, only used to report the mean force
  joints: free             # free | locked | ic2 | a list per joint (free, locked, or a torque impulse in N m s)
analysis:
  omega_bound: 0.4         # Omega~ bound of the feasible-impact plot (Figs. 5/6)
  grid: [81, 73]           # heat map: points along link 2 x impact angles
