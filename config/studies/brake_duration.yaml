# Paper §3.1.1: brake duration t_c. Expected: v_h and theta_h rise step-like (micro-contacts),
# then saturate: beyond some t_c the rover takes off before the brake ends, always at the same
# time. 2 terrains x 12 durations = 24 take-offs.
name: brake_duration
description: >
  Paper §3.1.1: take-off against the brake duration t_c at the terrain origin, mu = 0.45, on
  flat ground and on the 5-6 cm rock terrain.
config: ../takeoff.yaml
parts:
  - name: brake_duration
    analysis: sweep
    terrains: [flat, rocks_5_6cm]
    grid:
      brake.t_c_s: [0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.10, 0.15, 0.20]
