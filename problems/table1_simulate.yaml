# Fig. 11 of the paper (Section 6.2): the Table 1 robot with its links normal
# (q1 = -90 deg, q2 = 90 deg), base at rest with theta_b = 0; a 100 N force for
# 0.1 s from t = 0.5 s at the tip of link 2, normal to it (fixed in space).
#   preimpact simulate problems/table1_simulate.yaml --controller all
robot: table1_planar.yaml
simulation:
  q_deg: [-90, 90]          # joint angles q1, q2, deg
  base_position: [0, 0]     # m, base CM
  base_angle_deg: 0         # theta_b, deg
  t_end: 0.8                # s
  dt_out: 1.0e-3            # s, output step (finer inside the pulse)
  impact:
    type: pulse
    link: 2
    point: 1.0              # m from joint 2 (the tip); or "cop"
    angle_deg: 90           # from the link axis, counter-clockwise: normal to link 2
    force: 100              # N
    start: 0.5              # s
    duration: 0.1           # s
    shape: rect             # rect | half_sine
    frame: space            # space (fixed direction) | link (turns with link 2)
  saturate: true            # motor and wheel torque limits of the robot file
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
