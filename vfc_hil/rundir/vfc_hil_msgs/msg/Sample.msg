# One control cycle's sample: a row of samples.csv, its columns in their order, SI units.
# /vfc/sample of `vfc-hil export` and of `vfc-hil view --foxglove`.

float64 t      # [s] the SYNC's time, from the run's start (nominal in lockstep and offline)
int64 cycle    # [1] the control cycle's number, from 0
float64 q1     # [rad] joint 1's angle
float64 q2     # [rad] joint 2's angle
float64 qd1    # [rad/s] joint 1's Euler velocity estimate
float64 qd2    # [rad/s] joint 2's Euler velocity estimate
float64 x1     # [m] the tip's x1
float64 x2     # [m] the tip's x2
float64 xd1    # [m/s] the tip's velocity, x1
float64 xd2    # [m/s] the tip's velocity, x2
float64 v1     # [m/s] the velocity field v(x), x1
float64 v2     # [m/s] the velocity field v(x), x2
float64 e_c    # [m] the signed contouring error, positive inside the contour
float64 speed  # [m/s] the tip's speed
float64 tau1   # [N m] joint 1's commanded torque, as the drive received it
float64 tau2   # [N m] joint 2's commanded torque, as the drive received it
