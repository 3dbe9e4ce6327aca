# The planar space robot of the paper's Table 1 (Fig. 9).
# Distances are measured from each link's own joint along its axis.
robot:
  name: table1_planar
  kind: planar
  base:
    mass: 300            # kg
    inertia: 50          # kg m^2, about the base CM
    mount: [0.5, 0.5]    # m, joint 1 in the base frame, from the base CM
    actuation: reaction_wheel
    wheel_torque_limit: 50   # N m
  links:
    - name: link1
      mass: 30           # kg
      inertia: 3.33      # kg m^2, about the link CM
      cm: 0.3            # m from joint 1
      joint_distance: 1.0  # m, joint 2 sits at the tip of link 1
      length: 1.0        # m
      joint_limits_deg: [-180, 180]
      torque_limit: 50   # N m
      rate_limit_deg: 30 # deg/s
    - name: link2
      mass: 20
      inertia: 2.5
      cm: 0.3
      joint_distance: 1.0
      length: 1.0
      joint_limits_deg: [-170, 170]
      torque_limit: 50
      rate_limit_deg: 30
