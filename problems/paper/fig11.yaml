# Fig. 11: IC2 demonstration (Section 6.2): links normal (q1 = -90 deg,
# q2 = 90 deg), 100 N for 0.1 s from t = 0.5 s at the tip of link 2, normal to
# it; free joints against IC2. 11a: local reactions at joints 1 and 2;
# 11b: IC2 joint motor torques and the base reaction-wheel torque.
robot: ../table1_planar.yaml
state:
  q_deg: [-90, 90]
figure:
  id: fig11
  impact:
    link: 2
    point: 1.0             # m, the tip of link 2
    angle_deg: 90
    force_N: 100
    start_s: 0.5
    duration_s: 0.1
  controllers: [free, ic2]   # ic2: eq. (52)-(53) "cop" law; ic2-eq51 and ic2-ref are accepted too
  reaction_joints: [joint1, joint2]
  t_end_s: 0.8
  output_step_s: 1.0e-3
