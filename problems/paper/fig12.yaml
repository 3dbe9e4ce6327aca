# Fig. 12: IC2 joint motor torques and reaction-wheel torque for impacts at
# various points of link 2 (same pulse as Fig. 11). The torque changes sign
# where the impact point crosses the CoP (0.7167 m) and is near zero there.
robot: ../table1_planar.yaml
state:
  q_deg: [-90, 90]
figure:
  id: fig12
  impact:
    link: 2
    angle_deg: 90
    force_N: 100
    start_s: 0.5
    duration_s: 0.1
  sweep:
    point: [0.4, 0.5, 0.6, 0.7, cop, 0.8, 0.9, 1.0]
  controllers: [ic2]        # eq. (52)-(53) "cop" law; ic2-eq51 and ic2-ref are accepted too
  reaction_joints: [joint1, joint2]
  t_end_s: 0.7
  output_step_s: 1.0e-3
