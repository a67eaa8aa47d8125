# Controller node parameters: ros2 run hop_control controller --ros-args --params-file config/controller.yaml
controller:
  ros__parameters:
    beta_trial_rad_s2: 20.0      # trial hop brake deceleration
    beta_max_rad_s2: 1000.0      # refuse plans above this
    omega_f0_rad_s: 523.5987755982989   # wheel speed before each hop (5000 rpm)
    t_c_s: 0.05                  # brake duration
    g_m_s2: 1.0e-4               # local gravity for eq. 31 (and the shooting planner's uniform field)
    calibration_radius_m: 1.0    # drop the calibration beyond this distance
    hop_timeout_s: 120.0
    method: paper                # default planner: paper (eq. 31), shooting (integrated flight) or model
    hop_to_max_hops: 10          # /hop_to: hop budget (trial hops included) when the goal gives none
    hop_to_range_m: 50.0         # /hop_to: refuse goals farther than this
    gravity:                     # the field the shooting planner flies in: give it the simulator's
      model: uniform             # uniform (g_m_s2 along -z) or point_mass
      body: none                 # point_mass preset: none, kamooalewa, ryugu, bennu
      gm_m3_s2: 0.0              # point_mass with body none: GM, radius, spin period
      radius_m: 0.0
      spin_period_s: 0.0
      latitude_deg: 90.0         # where the terrain sits; 90 = north pole
