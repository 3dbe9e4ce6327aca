# An Omega~ bound that no pose can meet: tip-only contact, free joints, and
# Omega~ <= 1e-3 at every joint. `preimpact plan` exits 3, names omega_bound and
# reports the least Omega~ it could reach with the other guidelines held.
robot: table1_planar.yaml
state:
  base_position_m: [0.0, 0.0]
  base_angle_deg: 0.0
  q_deg: [30.0, 60.0]
target:
  point_m: [1.097432, 1.795836]   # m: tip of link 2 at theta_b = 0, q = [20, 90] deg, system CM as at t = 0
  normal: [-0.939693, -0.342020]
  approach_speed_m_s: 0.05          # m/s
contact:
  segment_m: tip
impact:
  impulse_Ns: 1.0                  # N s
guidelines:
  normal_links: {tolerance_deg: 0.01, hard: true}
  normal_impact: {tolerance_deg: 0.01, hard: true}
  omega_bound: {bound: 1.0e-3, hard: true}
impact_mode:
  mode: free
base:
  position: cm
horizon:
  final_time_s: 10.0
