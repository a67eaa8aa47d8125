# The paper's take-off study (Ge & Zhang 2026, §2.2; SPEC §5): 6 x 13 + 6 x 100 = 678 take-offs.
# Setup: the rover at the terrain origin, y wheel pair, omega_f0 = 5000 rpm, beta = 104.72
# rad/s^2, t_c = 0.05 s, g = 1.0e-4 m/s^2, Table 1 contact: config/takeoff.yaml.
# Run: hop study config/studies/paper.yaml --out out/paper   (or: make study)
name: paper
description: >
  Ge & Zhang (2026) §2.2 on our terrains: a friction sweep at the terrain origin on each of the
  six rock-size terrains (Figs. 4-6), and 100 random take-off positions per terrain at mu = 0.75
  (Figs. 7-8, Table 2, one-way ANOVA).
config: ../takeoff.yaml
# The integrator's relative tolerance: 1e-7 instead of the configuration's 1e-8 for these 678
# take-offs. Over all of them v_h moves by at most 2.3e-5 relative (median 1.9e-7) and theta_h
# by at most 0.0007 deg, below every figure the report prints but a take-off time's fourth
# decimal, for 29 % fewer right-hand-side evaluations (tests/study/test_study.py holds the
# bound on a sample; docs/studies.md the measurement).
base:
  integrator.rtol: 1.0e-7
output: out/paper
parts:
  - name: friction_sweep
    analysis: friction
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    seeds: [0]
    grid:
      contact.friction_mu: [0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95, 1.05, 1.15, 1.25, 1.35]
  - name: monte_carlo
    analysis: positions
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    seeds: [0]
    set:
      contact.friction_mu: 0.75
    positions: {random: 100, seed: 1, margin_m: 0.25}
