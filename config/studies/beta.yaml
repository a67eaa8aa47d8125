# Paper §3.1.2 and eq. 30: brake deceleration beta. Expected: v_h close to proportional to beta
# (v_h = k beta), theta_h nearly constant. 3 terrains x 8 values = 24 take-offs.
name: beta
description: >
  Paper §3.1.2: take-off against the brake deceleration beta at the terrain origin, mu = 0.45,
  t_c = 0.05 s, with the proportional fit v_h = k beta of eq. 30.
config: ../takeoff.yaml
parts:
  - name: beta
    analysis: sweep
    fit: proportional
    terrains: [flat, rocks_5_6cm, rocks_11_12cm]
    grid:
      brake.beta_rad_s2: [20.0, 40.0, 60.0, 80.0, 104.72, 130.0, 160.0, 200.0]
