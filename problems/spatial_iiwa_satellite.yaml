# A 7-DOF LBR-iiwa-like arm on a 500 kg satellite (spatial robot).
# Joint frames, masses, CMs and inertias after the published LBR iiwa 14 model;
# every link quantity is in its own joint frame (README, "Spatial robots").
# Link 7's CM lies on its own axis: that link has no CoP.
robot:
  name: iiwa_satellite
  kind: spatial
  base:
    mass: 500                       # kg
    inertia: [[320, 4, -3], [4, 280, 2], [-3, 2, 240]]   # kg m^2, about the base CM, base axes
    mount: {xyz: [0.9, 0.0, 0.7575], rpy_deg: [0, 90, 0]}  # joint 1's frame, from the base CM
    actuation: reaction_wheels
    wheel_torque_limit: 2           # N m per axis
  links:
    - name: link1
      axis: [0, 0, 1]
      mass: 4.0
      cm: [0.0, -0.03, 0.12]
      inertia: [[0.1, 0, 0], [0, 0.09, 0], [0, 0, 0.02]]
      next: {xyz: [0, 0, 0.2025], rpy_deg: [90, 0, 180]}
      joint_limits_deg: [-170, 170]
      torque_limit: 320
      rate_limit_deg: 85
    - name: link2
      axis: [0, 0, 1]
      mass: 4.0
      cm: [0.0003, 0.059, 0.042]
      inertia: [[0.05, 0, 0], [0, 0.018, 0], [0, 0, 0.044]]
      next: {xyz: [0, 0.2045, 0], rpy_deg: [90, 0, 180]}
      joint_limits_deg: [-120, 120]
      torque_limit: 320
      rate_limit_deg: 85
    - name: link3
      axis: [0, 0, 1]
      mass: 3.0
      cm: [0.0, 0.03, 0.13]
      inertia: [[0.08, 0, 0], [0, 0.075, 0], [0, 0, 0.01]]
      next: {xyz: [0, 0, 0.2155], rpy_deg: [90, 0, 0]}
      joint_limits_deg: [-170, 170]
      torque_limit: 176
      rate_limit_deg: 100
    - name: link4
      axis: [0, 0, 1]
      mass: 2.7
      cm: [0.0, 0.067, 0.034]
      inertia: [[0.03, 0, 0], [0, 0.01, 0], [0, 0, 0.029]]
      next: {xyz: [0, 0.1845, 0], rpy_deg: [-90, 180, 0]}
      joint_limits_deg: [-120, 120]
      torque_limit: 176
      rate_limit_deg: 75
    - name: link5
      axis: [0, 0, 1]
      mass: 1.7
      cm: [0.0001, 0.021, 0.076]
      inertia: [[0.02, 0, 0], [0, 0.018, 0], [0, 0, 0.005]]
      next: {xyz: [0, 0, 0.2155], rpy_deg: [90, 0, 0]}
      joint_limits_deg: [-170, 170]
      torque_limit: 110
      rate_limit_deg: 130
    - name: link6
      axis: [0, 0, 1]
      mass: 1.8
      cm: [0.0, 0.0006, 0.0004]
      inertia: [[0.005, 0, 0], [0, 0.0036, 0], [0, 0, 0.0047]]
      next: {xyz: [0, 0.081, 0], rpy_deg: [-90, 180, 0]}
      joint_limits_deg: [-120, 120]
      torque_limit: 40
      rate_limit_deg: 135
    - name: link7
      axis: [0, 0, 1]
      mass: 0.3
      cm: [0.0, 0.0, 0.02]
      inertia: [[0.001, 0, 0], [0, 0.001, 0], [0, 0, 0.001]]
      tool: {xyz: [0, 0, 0.045]}    # the flange
      contact: {from: [0, 0, 0], to: [0, 0, 0.045], radius: 0.05}   # the struck flange capsule
      joint_limits_deg: [-175, 175]
      torque_limit: 40
      rate_limit_deg: 135
