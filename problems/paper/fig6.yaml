# Fig. 6: Omega~ against C_ID on lines of constant impact angle (eq. 7), with
# the design example of Section 3.3 (phi = 70 deg, Omega~ = 0.4). Points B and
# C are placed at the eq. (7) values 0.779 / 1.221 (the text's 0.68 / 1.32 is
# a misprint: README "Known deviations from the paper").
robot: ../table1_planar.yaml
figure:
  id: fig6
  omega_bound: 0.4
  phi_deg: [90, 80, 70, 60, 45, 30]   # constant-angle lines
  example_phi_deg: 70                 # angle of points B and C
  link: 2                             # link whose C_MD turns C_ID into impact points
  samples: 401
