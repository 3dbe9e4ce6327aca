# Stage 1 (impact pose) of the PUMA-like arm on a 300 kg satellite: its striker bar (link 6,
# CM off the wrist axis, I^c_st = 0) has a zero-reaction CoP line, so the planner can put the
# impact on it with the impulse along s (cop and normal_impact hard): every joint reaction and
# the satellite's disturbance then vanish. The target face x = 1.7 m faces the satellite.
# Run: preimpact plan problems/spatial_puma_plan.yaml --stage1-only
robot: spatial_puma_satellite.yaml
state:
  q_deg: [30, -60, 120, 20, 40, 0]
target:
  point_m: [1.7, 0.0, 0.9]
  normal: [-1.0, 0.0, 0.0]
impact:
  impulse_Ns: 1.0
  duration_s: 0.02
guidelines:
  cop: {tolerance_m: 1.0e-4, hard: true}
  normal_impact: {tolerance_deg: 0.01, hard: true}
  omega_bound: {bound: 0.05, hard: true}
  base_jump: {bound_m_s: 0.001, hard: false}
base:
  position: cm
