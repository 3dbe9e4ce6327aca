# Fig. 11 of the paper (Section 6.2): the Table 1 robot with its links normal
# (q1 = -90 deg, q2 = 90 deg), base at rest with theta_b = 0; a 100 N force for
# 0.1 s from t = 0.5 s at the tip of link 2, normal to it (fixed in space).
#   preimpact simulate problems/table1_simulate.yaml --controller all
robot: table1_planar.yaml
state:
  q_deg: [-90, 90]          # joint angles q1, q2, deg
  base_position_m: [0, 0]   # base CM, m
  base_angle_deg: 0         # theta_b, deg
impact:
  type: pulse               # pulse (prescribed force) | contact (compliant contact with impact.target)
  link: 2
  point: tip                # tip | cop | m from joint 2 along the axis | [x, y] in the link frame, m
  angle_deg: 90             # from the joint-to-CM line, counter-clockwise: normal to link 2
  force_N: 100              # (or impulse_Ns)
  start_s: 0.5
  duration_s: 0.1
  shape: rect               # rect | half_sine
  frame: space              # space (fixed direction) | link (turns with link 2)
simulation:
  t_end: 0.8                # s
  output_step_s: 1.0e-3     # output step (finer inside the pulse)
  saturate: true            # actuator limits of the robot file
controllers:
  run: [free, ic2]
  ctc:
    wn: 5.0                 # rad/s, natural frequency of eq. (56)
    zeta: 1.0
  ic2:
    law: cop                # cop (eq. 53) | eq51 (recursion) | reference (per-step least squares)
    during: replace         # the CTC is suspended during the impact (eq. 54)
    post: damp              # ctc (stiff hold) | damp | glide | free
    damping: 0.5            # N m s/rad, gentle post-impact joint damping
