# Fig. 10b: free joints, links normal, a 1 kN, 0.01 s pulse at link 2's CoP at
# various impact angles; local reaction force at joint 2.
robot: ../table1_planar.yaml
figure:
  id: fig10b
  q_deg: [-90, 90]
  impact:
    link: 2
    point: cop
    angle_deg: [30, 45, 60, 75, 90, 105, 120, 135, 150]
    force: 1000
    start: 0.0
    duration: 0.01
  controllers: [free]
  reaction_joints: [2]
  t_end: 0.03
  step: 1.0e-4
