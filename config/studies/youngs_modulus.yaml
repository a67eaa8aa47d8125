# Paper §3.1.3: stiffness through the layer's Young's modulus E (c_l scales with E). Expected:
# E acts mainly on v_h, hardly on theta_h; take-off time, v_h and theta_h first fall with E.
# 2 terrains x 7 values = 14 take-offs.
name: youngs_modulus
description: >
  Paper §3.1.3: take-off against the elastic layer's Young's modulus at the terrain origin,
  mu = 0.45, on flat ground and on the 5-6 cm rock terrain.
config: ../takeoff.yaml
parts:
  - name: youngs_modulus
    analysis: sweep
    terrains: [flat, rocks_5_6cm]
    grid:
      contact.youngs_modulus_pa: [1.0e+5, 2.0e+5, 4.72e+5, 1.0e+6, 2.0e+6, 5.0e+6, 1.0e+7]
