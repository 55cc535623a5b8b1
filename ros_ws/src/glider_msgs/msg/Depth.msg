# Depth of the glider (pressure sensor).
#
# Inertial frame: x horizontal, z positive DOWN, so z is the depth below the surface.

# header.stamp: time of the measurement; header.frame_id: inertial frame name.
std_msgs/Header header

# Depth z of the centre of buoyancy [m], positive down.
float64 z

# Variance of z [m^2].
float64 variance
