# Paper §3.1.4: friction coefficient. Expected: take-off time falls slightly with mu, v_h
# changes little (its trend depends on the terrain), theta_h = arccot(mu).
# 3 terrains x 7 values = 21 take-offs.
name: friction
description: >
  Paper §3.1.4: take-off against the friction coefficient at the terrain origin on flat ground
  and on the 3-4 cm and 9-10 cm rock terrains.
config: ../takeoff.yaml
parts:
  - name: friction
    analysis: friction
    terrains: [flat, rocks_3_4cm, rocks_9_10cm]
    grid:
      contact.friction_mu: [0.15, 0.35, 0.55, 0.75, 0.95, 1.15, 1.35]
