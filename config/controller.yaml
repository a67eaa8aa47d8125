# Controller node parameters: ros2 run hop_control controller --ros-args --params-file config/controller.yaml
controller:
  ros__parameters:
    beta_trial_rad_s2: 20.0      # trial hop brake deceleration
    beta_max_rad_s2: 1000.0      # refuse plans above this
    omega_f0_rad_s: 523.5987755982989   # wheel speed before each hop (5000 rpm)
    t_c_s: 0.05                  # brake duration
    g_m_s2: 1.0e-4               # local gravity for eq. 31
    calibration_radius_m: 1.0    # drop the calibration beyond this distance
    hop_timeout_s: 120.0
    method: paper
