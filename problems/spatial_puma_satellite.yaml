# A 6-DOF PUMA-like arm on a 300 kg satellite (spatial robot): waist, shoulder,
# elbow and a three-axis wrist, masses and inertias of the PUMA 560's order of
# magnitude, every link quantity in its own joint frame (README, "Spatial robots").
# Link 6 carries a striker bar along its x axis whose CM is off the wrist axis
# with I^c_st = 0: it has a zero-reaction CoP line (the 3-D case of the CoP
# literature). Links 1 and 5 have their CMs on their axes (no CoP).
robot:
  name: puma_satellite
  kind: spatial
  base:
    mass: 300                       # kg
    inertia: [[60, 0, 0], [0, 55, 0], [0, 0, 50]]   # kg m^2, about the base CM, base axes
    mount: {xyz: [0.8, 0.0, 0.5]}   # joint 1's frame from the base CM (waist axis along base z)
    actuation: reaction_wheels
    wheel_torque_limit: 1           # N m per axis
  links:
    - name: waist
      axis: [0, 0, 1]
      mass: 13.0
      cm: [0.0, 0.0, 0.3]
      inertia: [[0.35, 0, 0], [0, 0.35, 0], [0, 0, 0.3]]
      next: {xyz: [0, 0.2435, 0.6604], rpy_deg: [-90, 0, 0]}
      joint_limits_deg: [-160, 160]
      torque_limit: 97
      rate_limit_deg: 150
    - name: upper_arm
      axis: [0, 0, 1]
      mass: 17.4
      cm: [0.2, 0.0, -0.05]
      inertia: [[0.13, 0, 0], [0, 0.524, 0], [0, 0, 0.539]]
      next: {xyz: [0.4318, 0, -0.15]}
      joint_limits_deg: [-225, 45]
      torque_limit: 186
      rate_limit_deg: 150
    - name: forearm
      axis: [0, 0, 1]
      mass: 4.8
      cm: [0.02, -0.2, 0.0]
      inertia: [[0.076, 0, 0], [0, 0.0125, 0], [0, 0, 0.086]]
      next: {xyz: [0.0203, -0.4318, 0], rpy_deg: [90, 0, 0]}
      joint_limits_deg: [-45, 225]
      torque_limit: 89
      rate_limit_deg: 150
    - name: wrist_roll
      axis: [0, 0, 1]
      mass: 0.82
      cm: [0.0, 0.019, 0.0]
      inertia: [[0.0018, 0, 0], [0, 0.0018, 0], [0, 0, 0.0013]]
      next: {xyz: [0, 0, 0], rpy_deg: [-90, 0, 0]}
      joint_limits_deg: [-110, 170]
      torque_limit: 24
      rate_limit_deg: 300
    - name: wrist_pitch
      axis: [0, 0, 1]
      mass: 0.34
      cm: [0.0, 0.0, 0.0]
      inertia: [[0.0003, 0, 0], [0, 0.0004, 0], [0, 0, 0.0003]]
      next: {xyz: [0, 0, 0], rpy_deg: [90, 0, 0]}
      joint_limits_deg: [-100, 100]
      torque_limit: 20
      rate_limit_deg: 300
    - name: striker
      axis: [0, 0, 1]
      mass: 3.0
      cm: [0.06, 0.0, 0.10]         # off the wrist axis by rho = 0.06 m
      inertia: [[0.01, 0, 0], [0, 0.015, 0], [0, 0, 0.008]]
      tool: {xyz: [0.15, 0, 0.10]}  # the bar's end
      contact: {from: [0, 0, 0.10], to: [0.15, 0, 0.10], radius: 0.015}   # the striker bar
      joint_limits_deg: [-266, 266]
      torque_limit: 21
      rate_limit_deg: 300
