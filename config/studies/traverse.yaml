# Traverses to a goal (issue 17): from a settled start, hop towards a goal 2, 5 or 10 m away
# (random heading per start), re-calibrating from each hop and re-planning, until the rover
# rests within 0.5 m of the goal or 10 hops (trial hops included) are spent; every hop followed
# to rest (hop_sim.control.strategy.traverse, the code behind the controller's /hop_to).
# Methods: paper (eqs. 30-31 re-calibrated on every hop: the paper's strategy repeated),
# model (each hop's first touchdown aimed at the goal), model_rest (each hop's median rest,
# predicted by an ensemble of 12 perturbed models, aimed at the goal).
# Size: (2 + 6 x 2) starts x 3 goals x 3 methods = 126 traverses.
# Run: hop study config/studies/traverse.yaml
name: traverse
description: >
  Multi-hop traverses to goals 2-10 m away on flat ground and the six rock terrains: how often
  each planner brings the rover to rest within 0.5 m of the goal, in how many hops, and how far
  it ends when it does not.
config: ../takeoff.yaml
output: out/traverse
parts:
  - name: flat
    analysis: control
    terrains: [flat]
    positions: {random: 2, seed: 11}
    control:
      targets_m: [2.0, 5.0, 10.0]
      methods: [paper, model, model_rest]
      traverse: {tolerance_m: 0.5, max_hops: 10}
  - name: rocks
    analysis: control
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    positions: {random: 2, seed: 11}
    control:
      targets_m: [2.0, 5.0, 10.0]
      methods: [paper, model, model_rest]
      traverse: {tolerance_m: 0.5, max_hops: 10}
