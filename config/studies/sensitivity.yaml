# How sure is a take-off (issue 18): at the first 10 of the paper study's random spots on each
# rock terrain (monte_carlo's positions, seed 1), the configured take-off and 4 poses x 8 models
# (the models a Latin hypercube shared by every spot), from the ensemble's uncertainty model
# (start within +-0.5 mm and +-0.05 deg, ground tilt within +-0.05 deg; Young's modulus x
# 1/1.2..1.2, damping x 1/1.5..1.5, v_eps x 1/2..2, rtol 1e-9..1e-6), once at the paper's brake
# (beta = 104.72 rad/s^2) and once at the controller's trial hop (beta = 20 rad/s^2), whose
# k = v_h / beta the control strategy carries over.
# 2 x 6 x 10 x 33 = 3,960 take-offs. Run: hop study config/studies/sensitivity.yaml --out out/sensitivity
name: sensitivity
description: >
  Variance decomposition of v_h and theta_h into terrain, spot, pose and model parts at 10 spots
  per rock terrain (4 poses x 8 models each), at the paper's beta and at the trial hop's beta;
  which spots are fragile and how they are held.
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
