# Flywheel brake command (paper eq. 2): the braked pair's speed relative to the shell is
# omega_f0 - beta t for 0 <= t < t_c, then constant; a wheel that reaches zero relative speed
# while braked locks to the shell.

string wheel_pair                     # body axis of the braked pair: "x", "y" or "z"
float64 omega_f0                      # initial wheel speed relative to the shell [rad/s], about +axis
float64 beta                          # brake angular deceleration magnitude [rad/s^2], >= 0
float64 t_c                           # brake duration [s], >= 0
