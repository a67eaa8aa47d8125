# Which of our modelling choices move Table 2: the 600 Monte Carlo take-offs of paper.yaml (same
# terrains, same positions, mu = 0.75, the rover settled at rest) with the rocks sitting on the
# ground or half sunk instead of a quarter (terrain.embed_fraction, not given by the paper), and
# with the friction regularisation ten times sharper (contact.v_eps_m_s, not given by the paper).
# 1,800 take-offs. Run: hop study config/studies/table2_sensitivity.yaml --out out/table2_sensitivity
name: table2_sensitivity
description: >
  The Monte Carlo part of paper.yaml (six terrains x 100 random positions at mu = 0.75) with
  rocks sitting on the ground (embed_fraction 0), half sunk (0.5), and with v_eps = 1e-4 m/s.
config: ../takeoff.yaml
output: out/table2_sensitivity
parts:
  - name: rocks_on_the_ground
    analysis: positions
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    seeds: [0]
    set:
      contact.friction_mu: 0.75
      terrain.embed_fraction: 0.0
    positions: {random: 100, seed: 1, margin_m: 0.25}
  - name: rocks_half_sunk
    analysis: positions
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    seeds: [0]
    set:
      contact.friction_mu: 0.75
      terrain.embed_fraction: 0.5
    positions: {random: 100, seed: 1, margin_m: 0.25}
  - name: sharp_friction
    analysis: positions
    terrains: [rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm, rocks_11_12cm]
    seeds: [0]
    set:
      contact.friction_mu: 0.75
      contact.v_eps_m_s: 1.0e-4
    positions: {random: 100, seed: 1, margin_m: 0.25}
