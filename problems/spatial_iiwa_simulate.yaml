# A 5 ms half-sine strike on the flange of the 7-DOF iiwa-like arm on a 500 kg satellite,
# simulated with `preimpact simulate` under free joints, locked joints, the CTC and the
# regularised least-squares IC2 (link 7 has its CM on its axis: no CoP, so no couple rule).
# Try `--controller all`, `--json`, `--animate /tmp/iiwa_anim`; set `simulation.type: contact`
# and a `simulation.target` for a compliant contact with a free-floating body.
robot: spatial_iiwa_satellite.yaml
state:
  base_position_m: [0.0, 0.0, 0.0]
  base_rpy_deg: [0.0, 0.0, 0.0]
  q_deg: [20, 40, -30, -70, 25, 50, 0]
  dq_deg_s: [0, 0, 0, 0, 0, 0, 0]
impact:
  link: 7                          # the flange
  point: [0.05, 0.0, 0.045]        # m, link frame: the rim of the flange capsule
  direction: [0.0, 0.0, -1.0]      # the force on the robot
  direction_axes: world
  impulse_Ns: 2.0
  duration_s: 0.005
  shape: half_sine
  start_s: 0.01
  frame: space
simulation:
  type: pulse
  t_end_s: 1.5
  output_step_s: 0.001
  saturate: false                  # show what the laws ask for (IC2-ls needs 4-20 N m at the wrist, the wheels more than 2 N m)
controllers:
  run: [free, locked, ctc, ic2-ls]
  ic2: {mu: 0.01, post: damp, damping: 0.5}
