# A horizontal position fix at the surface (GPS, converted to the local inertial frame).
#
# Inertial frame: x horizontal along the vertical plane of the glide, z positive down.
# The observer resets its dead-reckoned x to it.

# header.stamp: time of the fix; header.frame_id: inertial frame name.
std_msgs/Header header

# Horizontal position x of the centre of buoyancy [m].
float64 x

# Variance of x [m^2].
float64 variance
