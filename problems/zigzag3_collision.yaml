# zigzag3_plan.yaml's robot, target and impact pose, from a state with link 3 folded the other
# way (q = [-2, 129, 50] deg; the base placed so that the system CM is where zigzag3_plan.yaml
# has it, so stage 1 finds the same pose: q = [30, 90, -90] deg, contact at link 3's CoP).
# The target is the half-plane behind its surface. Without the collision: section the
# minimum-effort approach swings link 3 through the target: its re-simulation has link 3
# 0.22 m inside the half-plane at t = 2.9 s. With it, every pair keeps 2 cm apart (links
# as capsules of radius 3 cm, the base a 0.8 m square) until the last 1.4 s, when links 2
# and 3 may touch the target (tests/test_collision_planar.py pins both).
robot:
  name: zigzag3
  kind: planar
  base:
    mass: 150            # kg
    inertia: 40          # kg m^2, about the base CM
    mount: [0.6, -0.2]   # m, joint 1 in the base frame, from the base CM
    actuation: reaction_wheel
    wheel_torque_limit: 50   # N m
  links:
    - name: link1
      mass: 12           # kg
      inertia: 0.9       # kg m^2, about the link CM
      cm: 0.35           # m from joint 1
      joint_distance: 0.9  # m, joint 2 at the tip of link 1
      length: 0.9        # m
      joint_limits_deg: [-180, 180]
      torque_limit: 50   # N m
      rate_limit_deg: 30 # deg/s
    - name: link2
      mass: 8
      inertia: 0.5
      cm: 0.3
      joint_distance: 0.8
      length: 0.8
      joint_limits_deg: [-180, 180]
      torque_limit: 50
      rate_limit_deg: 30
    - name: link3
      mass: 4
      inertia: 0.12
      cm: 0.2
      joint_distance: 0.5
      length: 0.5
      joint_limits_deg: [-180, 180]
      torque_limit: 50
      rate_limit_deg: 30
state:
  base_position_m: [0.027924480, 0.041199540]   # m: the system CM where zigzag3_plan.yaml has it
  base_angle_deg: 0.0
  q_deg: [-2.0, 129.0, 50.0]
  base_velocity_m_s: [0.0, 0.0]     # m/s
  base_rate_deg_s: 0.0            # deg/s
  dq_deg_s: [0.0, 0.0, 0.0]    # deg/s
target:
  point_m: [1.310103330, 1.108680735]  # m, inertial
  normal: [0.5, -0.866025404]        # outward surface normal of the target
  shape: halfspace                   # the target's body: the half-plane behind its surface
  velocity_m_s: [0.0, 0.0]          # m/s
  approach_speed_m_s: 0.05          # m/s along -normal at contact
contact:
  segment_m: [0.05, 0.5]          # m from joint 3 along link 3
impact:
  impulse_Ns: 1.0                  # N s
  duration_s: 0.01                # s
guidelines:
  normal_links: {tolerance_deg: 0.01, hard: true}
  normal_impact: {tolerance_deg: 0.01, hard: true}
  cop: {tolerance_m: 1.0e-3, hard: false}
  joint_at_cop: {tolerance_m: 1.0e-3, hard: false}   # design only: joints 2, 3 are not at links 1, 2's CoPs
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
  omega_weights: [1.0, 1.0, 1.0]
  base_jump_weight: 1.0
  effort_weight: 1.0e-3
  time_weight: 0.01
solver:
  max_iter: 200
  base_starts_deg: [0.0, -45.0, 45.0]
collision:
  clearance_m: 0.02             # m between every pair's surfaces until contact
  radius_m: 0.03                # m, every link a capsule of this radius
  base_box: {size: [0.8, 0.8]}  # m, the base rectangle about its CM
