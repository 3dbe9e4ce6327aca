# Uncertainty campaign over the Table 1 plan (problems/table1_plan.yaml, planned first):
# +/- 2 cm contact error along link 2, 5 mm across it, +/- 5 deg impact direction error,
# +/- 10 % impulse, timing and duration errors, 0.2 deg joint-angle error and +/- 10 % link
# masses and inertias. 10,000 impulse-model cases and 200 time-domain cases (free joints and IC2).
#   preimpact campaign problems/table1_campaign.yaml --workers 2 --out campaign --plot campaign/plots
# The time-domain cases keep the nominal robot numbers (robot: nominal): the simulator folds the
# numbers into its closed loops, so robot: case rebuilds them for every case (about 100 s more
# here on 2 workers); the impulse cases perturb the robot numbers either way.
campaign:
  base: table1_plan.yaml
  seed: 2026
  cases: 10000
  batch: 500
  uncertain:
    contact_along_m: {dist: uniform, low: -0.02, high: 0.02}
    contact_across_m: {dist: uniform, low: -0.005, high: 0.005}
    direction_deg: {dist: uniform, low: -5, high: 5}
    impulse_rel: {dist: uniform, rel: 0.1}
    start_s: {dist: truncnormal, mean: 0, sd: 0.002, low: -0.005, high: 0.005}
    duration_rel: {dist: uniform, rel: 0.2}
    q_deg: {dist: truncnormal, mean: 0, sd: 0.2, low: -0.6, high: 0.6}
    robot:
      "links[0].mass": {dist: uniform, rel: 0.1}
      "links[1].mass": {dist: uniform, rel: 0.1}
      "links[0].inertia": {dist: uniform, rel: 0.1}
      "links[1].inertia": {dist: uniform, rel: 0.1}
  time_domain:
    cases: 200
    controllers: [free, ic2]
    batch: 20
    post_s: 0.05
    robot: nominal
