# A 3-link zig-zag: the feasible impact pose turns joint 2 by +90 deg and joint 3 by
# -90 deg, a sign pattern of the normal links that a search trying only "all +90" or
# "all -90" never sees (it reported this problem infeasible, issue 8). The target was
# placed on the pose theta_b = 0, q = [30, 90, -90] deg, contact at link 3's CoP
# (l_cop = 0.2 + 0.12 / (4 x 0.2) = 0.35 m), the system CM where momentum conservation
# keeps it (at rest: the initial CM, base position: cm); the target point and normal
# below are that pose's contact point and link-3 normal (9 decimals). Every exact
# joint reaction of that pose vanishes (free joints, links normal, CoP impact).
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
  base_position_m: [0.0, 0.0]     # m
  base_angle_deg: 0.0
  q_deg: [20.0, 60.0, -40.0]
  base_velocity_m_s: [0.0, 0.0]     # m/s
  base_rate_deg_s: 0.0            # deg/s
  dq_deg_s: [0.0, 0.0, 0.0]    # deg/s
target:
  point_m: [1.310103330, 1.108680735]  # m, inertial
  normal: [0.5, -0.866025404]        # outward surface normal of the target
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
