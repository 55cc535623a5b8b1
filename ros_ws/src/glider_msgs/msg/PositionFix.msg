# A horizontal position fix at the surface (GPS, converted to the local inertial frame).
#
# Inertial frame (map_ned): x north (in the planar simulator: along the vertical plane of
# the glide), y east, z positive down. The observer resets its dead-reckoned position to it.
# A planar fix has variance_y = 0: y is not fixed.

# header.stamp: time of the fix; header.frame_id: inertial frame name.
std_msgs/Header header

# Horizontal position x of the centre of buoyancy [m].
float64 x

# Variance of x [m^2].
float64 variance

# Horizontal position y (east) of the centre of buoyancy [m].
float64 y

# Variance of y [m^2]; 0: the fix has no y (a planar fix).
float64 variance_y
