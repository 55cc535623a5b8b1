# Position of the movable point mass (the internal "battery" mass that trims pitch).
#
# Body frame: x (e1) forward along the long axis, z (e3) down. The position is given
# relative to the centre of buoyancy (the body-frame origin in Leonard and Graver 2001).

# header.stamp: time of the measurement; header.frame_id: body frame name.
std_msgs/Header header

# Position of the movable mass along body e1 (forward) [m].
float64 rp1

# Position of the movable mass along body e3 (down) [m].
float64 rp3

# Variance of rp1 [m^2].
float64 variance_rp1

# Variance of rp3 [m^2].
float64 variance_rp3
