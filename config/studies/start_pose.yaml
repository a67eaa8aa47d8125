# How the rover is put down before the brake, against the paper's Table 2: the 600 Monte Carlo
# take-offs of paper.yaml (same terrains, same positions, mu = 0.75) with the rover not settled
# at rest but placed level: lowered onto the terrain and pressed in, level, until the springs
# carry its weight (it has not tipped onto its supports; it starts tipping as the brake starts),
# and held level 2 mm above the terrain (the brake starts in the air). The paper puts its rover
# "directly above the origin" (§2.2) and does not say how it comes to rest. 1,200 take-offs.
# Run: hop study config/studies/start_pose.yaml --out out/start_pose
name: start_pose
description: >
  The Monte Carlo part of paper.yaml (six terrains x 100 random positions at mu = 0.75) with the
  rover placed level instead of settled: pressed onto the terrain until the springs carry it,
  and 2 mm above it.
config: ../takeoff.yaml
output: out/start_pose
parts:
  - name: placed_pressed
    analysis: positions
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    seeds: [0]
    set:
      contact.friction_mu: 0.75
      start.placement: placed
    positions: {random: 100, seed: 1, margin_m: 0.25}
  - name: placed_2mm_above
    analysis: positions
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    seeds: [0]
    set:
      contact.friction_mu: 0.75
      start.placement: placed
      start.clearance_m: 0.002
    positions: {random: 100, seed: 1, margin_m: 0.25}
