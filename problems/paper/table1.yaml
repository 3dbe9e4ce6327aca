# Table 1 of the paper: the planar robot's links and their CoP distances.
# Regenerate: preimpact reproduce --out DIR --only table1
robot: ../table1_planar.yaml
figure:
  id: table1
  printed_cop_m: [0.67, 0.72]  # Table 1's CoP column (link 1, link 2), rounded in print
