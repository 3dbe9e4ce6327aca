# Stage 1 (impact pose) of the 7-DOF iiwa-like arm on a 500 kg satellite: the flange capsule
# (link 7, radius 5 cm) strikes a flat target face x = 1.6 m whose outward normal points back
# at the satellite, with a 2 N s impulse that may lean up to 10 deg from the normal.
# Link 7 has its CM on its own axis, so it has no CoP: cop and normal_impact are reported
# not applicable and the exact joint reactions are minimised. The base may turn and move
# (position: cm keeps the system CM where momentum conservation puts it: here at rest).
# Run: preimpact plan problems/spatial_iiwa_plan.yaml --stage1-only
robot: spatial_iiwa_satellite.yaml
state:
  base_position_m: [0.0, 0.0, 0.0]
  base_rpy_deg: [0.0, 0.0, 0.0]
  q_deg: [20, 40, -30, -70, 25, 50, 0]
target:
  point_m: [1.6, 0.0, 0.5]
  normal: [-1.0, 0.0, 0.0]          # outward normal of the target face
  cone_half_angle_deg: 10.0         # admissible impulse directions about the normal
contact:
  segment_m: [0.01, 0.045]          # the flange capsule from 1 cm above joint 7 to its face
impact:
  impulse_Ns: 2.0
  duration_s: 0.02
  joints: free
guidelines:
  cop: {tolerance_m: 1.0e-3, hard: false}            # not applicable: link 7 has no CoP
  normal_impact: {tolerance_deg: 1.0, hard: false}   # not applicable: link 7 has no CoP
  omega_bound: {bound: 0.99, hard: true}             # every joint's reaction force below 0.99 |P|
  base_jump: {bound_m_s: 0.01, hard: true}           # the satellite's velocity jump, m/s
  base_rate_jump: {bound_deg_s: 0.5, hard: true}     # the satellite's rate jump, deg/s
base:
  position: cm
  time_s: 0.0
solver:
  max_iter: 300
  tol: 1.0e-8
