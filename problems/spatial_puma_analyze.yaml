# One impact on the PUMA-like arm's striker bar (link 6), analysed with
# `preimpact analyze`: struck at its CoP, along its s direction, every joint free.
# No joint sends any force or bearing moment (the 3-D CoP: rho > 0, I^c_st = 0).
# Try `--point tip`, `--point tip --joints ic2` (IC2 takes the force out of every joint again),
# `--joints ls`, `--direction 0,0,-1`.
robot: spatial_puma_satellite.yaml
state:
  q_deg: [30, -60, 120, 20, 40, 0]   # joints 1..6 (base at the origin, at rest)
impact:
  link: 6
  point: cop                         # tip | cop | best | [x, y, z] in the link frame, m
  direction: s                       # the link's CoP direction (or [dx, dy, dz])
  impulse_Ns: 1.0
  duration_s: 0.02
  joints: free
analysis:
  grid: [31, 24]
