# Variable ballast mass (the mass of water in the buoyancy engine).

# header.stamp: time of the measurement.
std_msgs/Header header

# Variable ballast mass m_b [kg].
float64 mb

# Variance of mb [kg^2].
float64 variance
