# Simulator node parameters (ROS 2 parameter file): ros2 run hop_sim simulator --ros-args --params-file config/simulator.yaml
# Any configuration key (see config/takeoff.yaml) may be set here by its nested name;
# `config_file` loads a whole project configuration first, then these override it.
simulator:
  ros__parameters:
    state_rate_hz: 20.0          # rover state samples per simulated second in contact
    flight_state_rate_hz: 1.0    # ... and in flight
    real_time_factor: 0.0        # 0: publish as fast as the simulation computes
    terrain:
      preset: flat
      seed: 0
    contact:
      friction_mu: 0.45
    start:
      x_m: 0.0
      y_m: 0.0
