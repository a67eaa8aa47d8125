# How sure is a take-off (issue 18): at the first 10 of the paper study's random spots on each
# rock terrain (monte_carlo's positions, seed 1), the configured take-off and 4 poses x 8 models
# (the models a Latin hypercube shared by every spot), from the ensemble's uncertainty model
# (start within +-0.5 mm and +-0.05 deg, ground tilt within +-0.05 deg; Young's modulus x
# 1/1.2..1.2, damping x 1/1.5..1.5, v_eps x 1/2..2, rtol 1e-9..1e-6), once at the paper's brake
# (beta = 104.72 rad/s^2) and once at the controller's trial hop (beta = 20 rad/s^2), whose
# k = v_h / beta the control strategy carries over.
# And the paper's friction sweep (the terrain origin, 13 values of mu on each rock terrain) under
# the same 8 models, to judge the sweep's conclusions ("rock size moves v_h more than mu") under
# each: 6 x 13 x 9 = 702 take-offs; and the sweep once more at the uncertainty model's least
# damping alone (x 1/1.5, the rest as configured): 78.
# 3,960 + 702 + 78 = 4,740 take-offs. Run: hop study config/studies/sensitivity.yaml --out out/sensitivity
name: sensitivity
description: >
  Variance decomposition of v_h and theta_h into terrain, spot, pose and model parts at 10 spots
  per rock terrain (4 poses x 8 models each), at the paper's beta and at the trial hop's beta;
  which spots are fragile and how they are held; and the paper's friction sweep under the same
  models.
config: ../takeoff.yaml
output: out/sensitivity
parts:
  - name: paper_beta
    analysis: sensitivity
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    set:
      contact.friction_mu: 0.75
    positions: {random: 10, seed: 1, margin_m: 0.25}
    perturb: {poses: 4, models: 8, seed: 0}
  - name: trial_beta
    analysis: sensitivity
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    set:
      contact.friction_mu: 0.75
      brake.beta_rad_s2: 20.0
    positions: {random: 10, seed: 1, margin_m: 0.25}
    perturb: {poses: 4, models: 8, seed: 0}
  - name: friction_models
    analysis: friction
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    grid:
      contact.friction_mu: [0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95, 1.05, 1.15, 1.25, 1.35]
    perturb: {models: 8, seed: 0}
  - name: friction_least_damping
    analysis: friction
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    set:
      contact.damping_n_s_m3: 6.6666667e7
    grid:
      contact.friction_mu: [0.15, 0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85, 0.95, 1.05, 1.15, 1.25, 1.35]
