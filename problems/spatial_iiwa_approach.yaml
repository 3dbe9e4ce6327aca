# The approach of the 7-DOF iiwa-like arm on its 500 kg satellite (problems/spatial_iiwa_satellite.yaml)
# from rest to contact with a slowly moving target (README, "Spatial approach"). The terminal pose
# (joint angles and base attitude) is the impact pose; the base position at contact follows from the
# momentum (here zero: the system CM stays put). The target point is omitted, so it is placed where
# the pose puts the flange's contact point (contact_s_m along the flange, on its capsule surface).
robot: spatial_iiwa_satellite.yaml
state:
  base_position_m: [0.0, 0.0, 0.0]
  base_rpy_deg: [0.0, 0.0, 0.0]
  q_deg: [0, 30, 0, 60, 0, 30, 0]
pose:
  q_deg: [30, 60, 15, 30, 20, 60, 10]
  # the attitude the base reaches when the joints follow a rest-to-rest cubic with the wheels idle
  base_quaternion_xyzw: [0.0011371471, -0.0053911663, -0.0056077875, 0.999969097]
  contact_s_m: 0.045                # the flange's end
target:
  velocity_m_s: [0.01, 0.0, 0.0]
  normal: [-0.1212, -0.8041, 0.582] # the flange approaches along its own axis
  approach_speed_m_s: 0.05
  shape: halfspace                  # none | sphere (radius_m) | box (size_m) | halfspace
horizon:
  final_time_s: 3.0
  intervals: 50
  stages: 2                         # Radau IIA, order 3: verified to 1e-5 m, 2.3x faster than 3 stages
approach:
  pose_tolerance_deg: 0.01
  effort_weight: 1.0
collision:
  clearance_m: 0.02
  radius_m: {link1: 0.07, link2: 0.07, link3: 0.06, link4: 0.06, link5: 0.05, link6: 0.05, link7: 0.05}
  base_box: {size: [1.8, 1.6, 1.6]}
solver:
  ocp: ipopt
