# Measured or estimated pitch angle of the glider.
#
# Frames: body frame x (e1) forward along the long axis, z (e3) down; inertial frame
# x horizontal, z positive down (depth). theta is the rotation of the body frame about
# the inertial y axis, positive nose-up (Leonard and Graver 2001).

# header.stamp: time of the measurement; header.frame_id: body frame name.
std_msgs/Header header

# Pitch angle [rad], positive nose-up.
float64 theta

# Variance of theta [rad^2]. 0 if unknown / noise-free.
float64 variance
