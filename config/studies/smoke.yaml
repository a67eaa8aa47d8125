# A tiny study for the tests: every analysis on flat ground, 7 take-offs of ~0.1 s each.
name: smoke
description: Smoke test of the study machinery on flat ground.
config: ../takeoff.yaml
parts:
  - name: friction
    analysis: friction
    terrains: [flat]
    grid:
      contact.friction_mu: [0.45, 0.75]
  - name: beta
    analysis: sweep
    fit: proportional
    terrains: [flat]
    grid:
      brake.beta_rad_s2: [52.36, 104.72]
  - name: positions
    analysis: positions
    terrains: [flat]
    set:
      contact.friction_mu: 0.75
    positions: {random: 3, seed: 1}
