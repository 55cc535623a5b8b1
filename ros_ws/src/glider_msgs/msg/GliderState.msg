# Full longitudinal-plane state of the glider (Leonard and Graver 2001).
#
# Frames: inertial x horizontal, z positive down (depth); body x (e1) forward along the
# long axis, z (e3) down; theta positive nose-up. All SI units, angles in radians.
# Used for ground truth (truth/state, empty covariance) and for the estimate
# (estimate/state, with covariance).

# header.stamp: time of validity of the state; header.frame_id: inertial frame name.
std_msgs/Header header

# Inertial horizontal position x [m].
float64 x
# Inertial depth z [m], positive down.
float64 z
# Pitch angle theta [rad], positive nose-up.
float64 theta
# Pitch rate omega2 (body angular velocity about e2) [rad/s].
float64 omega2
# Body-frame velocity along e1 (forward) v1 [m/s].
float64 v1
# Body-frame velocity along e3 (down) v3 [m/s].
float64 v3
# Movable mass position along body e1 rp1 [m], relative to the centre of buoyancy.
float64 rp1
# Movable mass position along body e3 rp3 [m], relative to the centre of buoyancy.
float64 rp3
# Movable mass momentum along body e1 pp1 [kg m/s].
float64 pp1
# Movable mass momentum along body e3 pp3 [kg m/s].
float64 pp3
# Variable ballast mass mb [kg].
float64 mb

# Row-major 11x11 covariance of the state in the field order above
# (x, z, theta, omega2, v1, v3, rp1, rp3, pp1, pp3, mb), mixed SI units.
# Empty for ground truth.
float64[] covariance
