# In-situ density of the water at the glider (measured by a CTD, or from a profile).

# header.stamp: time of the measurement; header.frame_id: inertial frame name.
std_msgs/Header header

# In-situ density [kg/m^3].
float64 rho

# Variance of rho [(kg/m^3)^2]. 0 if unknown.
float64 variance
