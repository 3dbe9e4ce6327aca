# Fig. 12: IC2 joint motor torques and reaction-wheel torque for impacts at
# various points of link 2 (same pulse as Fig. 11). The torque changes sign
# where the impact point crosses the CoP (0.7167 m) and is near zero there.
robot: ../table1_planar.yaml
figure:
  id: fig12
  q_deg: [-90, 90]
  impact:
    link: 2
    point: [0.4, 0.5, 0.6, 0.7, cop, 0.8, 0.9, 1.0]
    angle_deg: 90
    force: 100
    start: 0.5
    duration: 0.1
  controllers: [ic2]        # eq. (52)-(53) "cop" law; ic2-eq51 and ic2-ref are accepted too
  reaction_joints: [1, 2]
  t_end: 0.7
  step: 1.0e-3
