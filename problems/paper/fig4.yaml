# Fig. 4: sensitivity of the fixed-pivot reaction impulse (eq. 7) to the
# impact angle (4a, one curve per C_ID) and to C_ID (4b, one curve per angle).
robot: ../table1_planar.yaml
figure:
  id: fig4
  c_id: [0.0, 0.25, 0.5, 0.75, 0.9, 1.0]   # curves of Fig. 4a (eq. 7 is symmetric: 2 - C_ID gives the same curve)
  phi_deg: [30, 45, 60, 75, 90]               # curves of Fig. 4b
  samples: 181                                # points per curve
