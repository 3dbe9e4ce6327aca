# Fig. 10c: the variant robot whose joint 2 sits at link 1's CoP
# (joint_distance of link 1 = 0.67 m; the link stays 1 m long), links normal,
# a 1 kN, 0.01 s pulse at link 2's CoP at various angles; local reaction force
# at joint 1.
robot:
  name: table1_joint2_at_cop
  kind: planar
  base: {mass: 300, inertia: 50, mount: [0.5, 0.5], actuation: reaction_wheel}
  links:
    - {name: link1, mass: 30, inertia: 3.33, cm: 0.3, joint_distance: 0.67, length: 1.0}
    - {name: link2, mass: 20, inertia: 2.5, cm: 0.3, joint_distance: 1.0, length: 1.0}
state:
  q_deg: [-90, 90]
figure:
  id: fig10c
  impact:
    link: 2
    point: cop
    force_N: 1000
    start_s: 0.0
    duration_s: 0.01
  sweep:
    angle_deg: [30, 45, 60, 75, 90, 105, 120, 135, 150]
  controllers: [free]
  reaction_joints: [joint1]
  t_end_s: 0.03
  output_step_s: 1.0e-4
