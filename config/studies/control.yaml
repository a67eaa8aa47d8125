# The control study (issue 7, SPEC §6): does the trial-hop strategy land where it aims?
# Each run: a start (settled at rest), a heading, a target and a method; per start and heading
# the trial hop at beta_trial = 20 rad/s^2 calibrates k and theta_h (eq. 30), each method plans
# beta, and every real hop starts from the same settled state (hop_sim.control.strategy).
# Methods: flat (no trial hop: k, theta_h from flat ground), paper (eqs. 30-31), repeated
# (k, theta_h again from the real hop's own take-off, a second hop), shooting (the integrated
# ballistic flight; equal to eq. 31 in uniform gravity, so only on the rotating body), model
# (beta from the hops the model predicts, corrected by the trial: control/strategy.py).
# Size: (2 + 36) starts x 5 targets x 4 methods + 2 headings x 4 targets x 5 methods = 800 runs.
# Run: hop study config/studies/control.yaml     (bigger: config/studies/control_full.yaml)
name: control
description: >
  Landing accuracy of the paper's trial-hop strategy (§3.2) against a flat-ground calibration
  without trial hop and a repeated calibration, on flat ground (followed to rest), on the six
  rock terrains (two seeds, three random starts each, followed to first touchdown), and on
  Ryugu's equator (flat ground, point-mass gravity with spin) with the shooting planner.
config: ../takeoff.yaml
output: out/control
parts:
  - name: flat
    analysis: control
    terrains: [flat]
    positions: {random: 2, seed: 7}
    control:
      targets_m: [0.5, 1.0, 2.0, 5.0, 10.0]
      methods: [flat, paper, repeated, model]
      follow: rest
  - name: rocks
    analysis: control
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    seeds: [0, 1]
    positions: {random: 3, seed: 7}
    control:
      targets_m: [0.5, 1.0, 2.0, 5.0, 10.0]
      methods: [flat, paper, repeated, model]
      follow: touchdown
  - name: ryugu_equator
    analysis: control
    terrains: [flat]
    set:
      gravity.model: point_mass
      gravity.body: ryugu
      gravity.latitude_deg: 0.0
    control:
      targets_m: [0.5, 1.0, 2.0, 5.0]
      headings_rad: [0.0, 3.141592653589793]   # east, west
      methods: [flat, paper, repeated, shooting, model]
      follow: touchdown
