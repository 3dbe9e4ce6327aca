# Fig. 10b: free joints, links normal, a 1 kN, 0.01 s pulse at link 2's CoP at
# various impact angles; local reaction force at joint 2.
robot: ../table1_planar.yaml
state:
  q_deg: [-90, 90]
figure:
  id: fig10b
  impact:
    link: 2
    point: cop
    force_N: 1000
    start_s: 0.0
    duration_s: 0.01
  sweep:
    angle_deg: [30, 45, 60, 75, 90, 105, 120, 135, 150]
  controllers: [free]
  reaction_joints: [joint2]
  t_end_s: 0.03
  output_step_s: 1.0e-4
