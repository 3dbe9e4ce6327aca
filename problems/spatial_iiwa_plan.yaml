# The 7-DOF iiwa-like arm on a 500 kg satellite, planned end to end (README, "Spatial planning"):
# stage 1, the impact pose: the flange capsule (link 7, radius 5 cm) strikes a flat target face
# (at x = 1.6 m at contact, drifting towards the satellite at 5 cm/s) whose outward normal points
# back at the satellite, with a 2 N s impulse that may lean up to 10 deg from the normal. Link 7
# has its CM on its own axis, so it has no CoP: cop and normal_impact are reported not applicable
# and the exact joint reactions are minimised. The base may move as momentum conservation puts
# it (position: cm; here at rest) and turn at most 0.5 deg
# per quaternion component from its attitude in `state:` (its 2 N m wheels cannot turn 500 kg much
# further in the approach). Stage 2, the approach from `state:` to contact in 4 s at 5 cm/s along
# -normal, keeping 1 cm between the links, the base box and the target face; then its
# re-simulation, and the simulation check of the impact under IC2 (ic2-ls: link 7 has no CoP).
# Run: preimpact plan problems/spatial_iiwa_plan.yaml [--animate DIR]
robot: spatial_iiwa_satellite.yaml
state:
  base_position_m: [0.0, 0.0, 0.0]
  base_rpy_deg: [0.0, 0.0, 0.0]
  q_deg: [-10, -20, -150, 90, 0, 10, 0]
target:
  point_m: [1.8, 0.0, 0.5]          # at t = 0: at contact (T = 4 s) it is at [1.6, 0, 0.5]
  normal: [-1.0, 0.0, 0.0]          # outward normal of the target face
  cone_half_angle_deg: 10.0         # admissible impulse directions about the normal
  velocity_m_s: [-0.05, 0.0, 0.0]   # the target drifts towards the satellite
  approach_speed_m_s: 0.05          # the flange's speed relative to the face at contact, along -normal
  shape: halfspace                  # the target's body for the collision model
contact:
  segment_m: [0.01, 0.045]          # the flange capsule from 1 cm above joint 7 to its face
impact:
  impulse_Ns: 2.0
  duration_s: 0.005                 # the simulation check's pulse
  joints: free
guidelines:
  cop: {tolerance_m: 1.0e-3, hard: false}            # not applicable: link 7 has no CoP
  normal_impact: {tolerance_deg: 1.0, hard: false}   # not applicable: link 7 has no CoP
  omega_bound: {bound: 0.99, hard: true}             # every joint's reaction force below 0.99 |P|
  base_jump: {bound_m_s: 0.01, hard: true}           # the satellite's velocity jump, m/s
  base_rate_jump: {bound_deg_s: 0.5, hard: true}     # the satellite's rate jump, deg/s
base:
  position: cm
  attitude_tolerance_deg: 0.5
horizon:
  final_time_s: 4.0                 # the approach, = the contact time
  intervals: 50
  stages: 2                         # Radau IIA, order 3: verified to 1e-5 m, 2.3x faster than 3 stages
approach:
  pose_tolerance_deg: 0.01
collision:
  clearance_m: 0.01
  radius_m: {link1: 0.07, link2: 0.07, link3: 0.06, link4: 0.06, link5: 0.05, link6: 0.04, link7: 0.05}
  base_box: {size: [1.8, 1.6, 1.6]}
controllers:                        # the simulation check (the keys of a spatial simulate file)
  run: [ic2-ls]                     # link 7 has no CoP: the regularised least-squares IC2
  ic2: {mu: 10.0}                   # 1/m^2: mu = 0.01 would command 66 N m of the 2 N m wheels
solver:
  max_iter: 300
  tol: 1.0e-8
  ocp: ipopt
