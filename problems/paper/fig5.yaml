# Fig. 5: admissible impact configurations (C_ID, phi) for Omega~ <= bound,
# bounded by the corrected eq. (39).
robot: ../table1_planar.yaml
figure:
  id: fig5
  omega_bound: 0.4     # non-dimensional reaction impulse bound
  samples: 361
