# Fig. 10a: free joints, links normal (q1 = -90 deg, q2 = 90 deg), a normal
# 1 kN, 0.01 s force pulse at points 0.1 .. 1.0 m along link 2 (and at its
# CoP); local reaction force at joint 2.
robot: ../table1_planar.yaml
state:
  q_deg: [-90, 90]         # base at the origin, at rest
figure:
  id: fig10a
  impact:
    link: 2
    angle_deg: 90          # force direction from the link axis, counter-clockwise
    force_N: 1000
    start_s: 0.0
    duration_s: 0.01
  sweep:
    point: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, cop]   # m from joint 2; cop = link 2's CoP
  controllers: [free]
  reaction_joints: [joint2]
  t_end_s: 0.03
  output_step_s: 1.0e-4
