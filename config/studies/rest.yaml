# Aiming at the rest point (issue 17): the same start, trial and target for three planners,
# every real hop followed to rest. paper (eqs. 30-31) and model aim the first touchdown;
# model_rest puts the median rest of an ensemble of 12 perturbed models (friction, damping and
# v_eps drawn in stated bands, each corrected by the trial) on the target and reports its
# 5-95 % band (hop_sim.control.strategy.plan_rest, /plan_hop with aim: rest).
# Size: (2 + 3 x 2) starts x 3 targets x 3 methods = 72 runs.
# Run: hop study config/studies/rest.yaml
name: rest
description: >
  Rest-point error of the rest-aimed model planner against touchdown-aimed hops, on flat
  ground and three rock terrains, and how often the real rest falls inside the predicted band.
config: ../takeoff.yaml
output: out/rest
parts:
  - name: flat
    analysis: control
    terrains: [flat]
    positions: {random: 2, seed: 13}
    control:
      targets_m: [1.0, 2.0, 5.0]
      methods: [paper, model, model_rest]
      follow: rest
  - name: rocks
    analysis: control
    terrains: [rocks_1_2cm, rocks_5_6cm, rocks_11_12cm]
    positions: {random: 2, seed: 13}
    control:
      targets_m: [1.0, 2.0, 5.0]
      methods: [paper, model, model_rest]
      follow: rest
