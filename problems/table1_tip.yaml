# Tip-only contact: the Table 1 robot strikes with the tip of link 2 (1.0 m, away
# from its CoP at 0.7167 m). Normal links and a normal impact still hold; the exact
# reaction impulses at the joints cannot vanish. With impact_mode ic2 the torque
# impulse at every joint and the wheel is (l_cop - l) x the normal impulse.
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
  duration_s: 0.01                # s
guidelines:
  normal_links: {tolerance_deg: 0.01, hard: true}
  normal_impact: {tolerance_deg: 0.01, hard: true}
  cop: {tolerance_m: 1.0e-3, hard: false}
impact_mode:
  mode: free
base:
  position: cm
horizon:
  t_min_s: 5.0
  t_max_s: 20.0
  intervals: 30
