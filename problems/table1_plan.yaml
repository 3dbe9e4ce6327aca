# Quick-start planning problem: the Table 1 robot strikes a target with the side of
# link 2, anywhere on [0.1, 1.0] m, free joints. The optimum is the CoP (0.7167 m),
# a normal impact, links normal to each other: zero exact reaction at both joints.
# The target was placed where that pose can reach it with the system CM where
# momentum conservation keeps it (base position: cm): the pose theta_b = 0,
# q = [20, 90] deg, contact at l_cop; its contact point and link-2 normal are the
# target point and normal below (6 decimals).
robot: table1_planar.yaml
state:
  base_position_m: [0.0, 0.0]     # m
  base_angle_deg: 0.0
  q_deg: [30.0, 60.0]
  base_velocity_m_s: [0.0, 0.0]     # m/s
  base_rate_deg_s: 0.0            # deg/s
  dq_deg_s: [0.0, 0.0]         # deg/s
target:
  point_m: [1.194338, 1.529590]  # m, inertial
  normal: [-0.939693, -0.342020]  # outward surface normal of the target
  velocity_m_s: [0.0, 0.0]          # m/s
  approach_speed_m_s: 0.05          # m/s along -normal at contact
contact:
  segment_m: [0.1, 1.0]           # m from joint 2 along link 2
impact:
  impulse_Ns: 1.0                  # N s
  duration_s: 0.01                # s
guidelines:
  normal_links: {tolerance_deg: 0.01, hard: true}
  normal_impact: {tolerance_deg: 0.01, hard: true}
  cop: {tolerance_m: 1.0e-3, hard: false}
  joint_at_cop: {tolerance_m: 1.0e-3, hard: false}   # design only: joint 2 sits at 1.0 m, link 1's CoP at 0.67 m
  omega_bound: {bound: 0.05, hard: true}
  base_jump: {bound_m_s: 0.01, hard: false}            # m/s
impact_mode:
  mode: free
base:
  actuation: reaction_wheel
  position: cm                  # system CM where momentum conservation puts it
horizon:
  t_min_s: 5.0                    # s
  t_max_s: 20.0                   # s
  intervals: 30
objective:
  omega_weights: [1.0, 1.0]
  base_jump_weight: 1.0
  effort_weight: 1.0e-3
  time_weight: 0.01
solver:
  max_iter: 200
  base_starts_deg: [0.0, -45.0, 45.0]
