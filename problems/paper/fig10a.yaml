# Fig. 10a: free joints, links normal (q1 = -90 deg, q2 = 90 deg), a normal
# 1 kN, 0.01 s force pulse at points 0.1 .. 1.0 m along link 2 (and at its
# CoP); local reaction force at joint 2.
robot: ../table1_planar.yaml
figure:
  id: fig10a
  q_deg: [-90, 90]
  impact:
    link: 2
    point: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, cop]   # m from joint 2; cop = link 2's CoP
    angle_deg: 90          # force direction from the link axis, counter-clockwise
    force: 1000            # N
    start: 0.0             # s
    duration: 0.01         # s
  controllers: [free]
  reaction_joints: [2]
  t_end: 0.03              # s
  step: 1.0e-4             # s
