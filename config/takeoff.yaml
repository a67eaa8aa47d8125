# The paper's take-off setup (Ge & Zhang 2026, §2.2 and Table 1), in ROS 2 parameter-file form.
# Keys flatten to dotted names (contact.friction_mu); `hop takeoff --set key=value` overrides any.
/**:
  ros__parameters:
    rover:
      edge_m: 0.20              # homogeneous cube, edge 0.20 m
      mass_kg: 20.0             # whole rover, the six 1 kg wheels included
      inertia_kg_m2: []         # [] = homogeneous cube, m a^2 / 6 about each axis
      flywheels:
        mass_kg: 1.0            # each of six thin rings
        diameter_m: 0.20
    contact:                    # Table 1
      youngs_modulus_pa: 4.72e5
      poisson_ratio: 0.4
      layer_thickness_m: 0.02
      damping_n_s_m3: 1.0e8
      damping_depth_m: 0.02
      friction_mu: 0.45
      v_eps_m_s: 1.0e-3         # friction regularisation speed (not in the paper)
    gravity:
      model: uniform
      g_m_s2: 1.0e-4            # straight down (-z)
    brake:                      # y pair, 5000 rpm, 1000 rpm/s for 0.05 s
      pair: "y"
      omega_f0_rad_s: 523.5987755982989
      beta_rad_s2: 104.72
      t_c_s: 0.05
    terrain:
      preset: flat
      seed: 0
    start:
      x_m: 0.0
      y_m: 0.0
      yaw_rad: 0.0
      placement: settled        # settled: at rest on what holds it; placed: level, lowered onto it
      clearance_m: 0.0          # placed: this far above the first terrain body under it
      rest: coulomb             # settled: coulomb (rigid contact, Coulomb friction holds it) or settle (the regularised model settles it)
    integrator:
      method: RK45
      rtol: 1.0e-8
      atol_scale: 1.0
