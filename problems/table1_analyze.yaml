# One impact on the paper's Table 1 robot, analysed with `preimpact analyze`.
# The links are normal to each other (q = [-90, 90] deg, the paper's Sec. 6.2
# configuration); link 2 is struck normally at the tip, 1 N s. Try
# `--point cop` (zero reaction at both joints), `--joints ic2`, `--angle-deg 70`.
robot: table1_planar.yaml
state:                       # the pre-impact state (README "Shared blocks: state")
  base_position_m: [0.0, 0.0]  # base CM
  base_angle_deg: 0.0        # base attitude
  q_deg: [-90.0, 90.0]       # joint angles q_1, q_2
  base_velocity_m_s: [0.0, 0.0]  # pre-impact (the impulse response does not depend on it)
  base_rate_deg_s: 0.0
  dq_deg_s: [0.0, 0.0]
impact:
  link: 2                    # impacted link (1-based or its name; default: the last)
  point: tip                 # m from the link's joint along its axis, cop, tip, or [x, y] in the link frame
  angle_deg: 90.0            # phi from link 2's joint-to-CM line, counter-clockwise (90: normal)
  impulse_Ns: 1.0            # (or force_N with duration_s)
  duration_s: 0.01           # only used to report the mean force
  joints: free               # free | locked | ic2 | a list per joint (free, locked, or a torque impulse in N m s)
analysis:
  omega_bound: 0.4           # Omega~ bound of the feasible-impact plot (Figs. 5/6)
  grid: [81, 73]             # heat map: points along link 2 x impact angles
