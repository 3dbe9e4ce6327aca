# Robust plan of the Table 1 robot (README "Robust plans"): the quick-start problem
# (table1_plan.yaml) with a thruster base that stage 1 may place anywhere, planned against
# +/-2 cm of contact error along link 2, +/-5 deg of impulse direction error and +/-10 % on
# the masses and inertias of both links.
#
# Why the base is free: with the base placed by the system CM (table1_plan.yaml) and the
# hard normal-links / normal-impact guidelines, the pose is fixed up to its sign-pattern
# family, so nothing is left to trade. With a free base every CoP pose of the family has
# Omega~ = 0 whatever the base attitude: the nominal objective is flat along it, and the
# nominal plan keeps whichever attitude its start had. Off the CoP, joint 2 sends a reaction
# along link 1 into joint 1 and the base, and the base yields most (effective mass
# 1 / (1/m_b + r_mount^2 / I_b) = 75 kg instead of 300 kg) when its mount arm is
# perpendicular to that reaction: the robust plan turns the base there.
robot: table1_planar.yaml
state:
  base_position_m: [0.0, 0.0]     # m
  base_angle_deg: 0.0
  q_deg: [30.0, 60.0]
target:
  point_m: [1.194338, 1.529590]   # m, inertial
  normal: [-0.939693, -0.342020]
  approach_speed_m_s: 0.05          # m/s
contact:
  segment_m: [0.1, 1.0]           # m from joint 2 along link 2
impact:
  impulse_Ns: 1.0                  # N s
  duration_s: 0.01                # s
guidelines:
  normal_links: {tolerance_deg: 0.01, hard: true}
  normal_impact: {tolerance_deg: 0.01, hard: true}
  cop: {tolerance_m: 1.0e-3, hard: false}
  omega_bound: {bound: 0.05, hard: true}          # on the nominal impact
  base_jump: {bound_m_s: 0.01, hard: false}           # m/s
impact_mode:
  mode: free
base:
  actuation: thrusters
  position: free
horizon:
  t_min_s: 5.0                    # s
  t_max_s: 20.0                   # s
  intervals: 30
objective:
  omega_weights: [1.0, 1.0]
  effort_weight: 1.0e-3
  time_weight: 0.01
robust:
  uncertain:
    contact_along_m: {dist: uniform, low: -0.02, high: 0.02}    # m along link 2
    direction_deg: {dist: uniform, low: -5.0, high: 5.0}        # deg
    robot:
      "links[0].mass": {dist: uniform, rel: 0.1}
      "links[0].inertia": {dist: uniform, rel: 0.1}
      "links[1].mass": {dist: uniform, rel: 0.1}
      "links[1].inertia": {dist: uniform, rel: 0.1}
  scenarios: 64
  seed: 1
  objective: cvar
  alpha: 0.9
  evaluation_cases: 10000
  evaluation_seed: 2
