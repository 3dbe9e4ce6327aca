# One impact on the 7-DOF iiwa-like arm on a 500 kg satellite, analysed with
# `preimpact analyze`. Link 7 (the flange) has its CM on its own axis, so it has
# no CoP: `point: best` takes the point of its contact capsule with the least
# reaction ratio for this impulse (the table also prints the ratio map's least).
# Try `--joints ic2` (refused: no CoP), `--joints ls`, `--point tip`, `--link 6 --point cop --direction s`.
robot: spatial_iiwa_satellite.yaml
state:
  base_position_m: [0.0, 0.0, 0.0]   # base frame origin (its CM)
  base_rpy_deg: [0.0, 0.0, 0.0]
  q_deg: [20, 40, -30, -70, 25, 50, 0] # joints 1..7
  dq_deg_s: [0, 0, 0, 0, 0, 0, 0]
impact:
  link: 7                          # the flange
  point: best                      # tip | cop | best | [x, y, z] in the link frame, m
  direction: [0.0, 0.0, -1.0]      # the impulse on the robot
  direction_axes: world            # world | link
  impulse_Ns: 2.0
  duration_s: 0.02                 # mean force and torques
  joints: free                     # free | locked | ic2 | ls | a list per joint
analysis:
  grid: [31, 36]                   # ratio map: stations along the flange segment x angles around it
