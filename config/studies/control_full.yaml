# The control study at full size (issue 7): config/studies/control.yaml with more seeds, starts
# and targets, and every real hop followed to rest (a hop to rest costs 5-12 s against 0.3-0.6 s
# to first touchdown). (2 + 90) starts x 7 targets x 3 methods + 2 x 5 x 4 = 1972 runs: about 3 h on 2 cores
# (estimated from the default study's hop costs; not run yet).
# Run: hop study config/studies/control_full.yaml
name: control_full
description: >
  Landing accuracy of the paper's trial-hop strategy (§3.2) against a flat-ground calibration
  without trial hop and a repeated calibration: flat ground and the six rock terrains (three
  seeds, five random starts each), first touchdown and rest; Ryugu's equator (flat ground,
  point-mass gravity with spin) with the shooting planner.
config: ../takeoff.yaml
output: out/control_full
parts:
  - name: flat
    analysis: control
    terrains: [flat]
    positions: {random: 2, seed: 7}
    control:
      targets_m: [0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0]
      methods: [flat, paper, repeated]
      follow: rest
  - name: rocks
    analysis: control
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    seeds: [0, 1, 2]
    positions: {random: 5, seed: 7}
    control:
      targets_m: [0.5, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0]
      methods: [flat, paper, repeated]
      follow: rest
  - name: ryugu_equator
    analysis: control
    terrains: [flat]
    set:
      gravity.model: point_mass
      gravity.body: ryugu
      gravity.latitude_deg: 0.0
    control:
      targets_m: [0.5, 1.0, 2.0, 5.0, 10.0]
      headings_rad: [0.0, 3.141592653589793]   # east, west
      methods: [flat, paper, repeated, shooting]
      follow: touchdown
