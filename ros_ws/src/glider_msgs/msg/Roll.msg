# Measured roll angle of the glider (attitude sensor).
#
# Frames: roll is the rotation of the body frame (base_link_frd) about its x axis (e1),
# positive starboard side down, in the z-y-x (heading, pitch, roll) order of map_ned.

# header.stamp: time of the measurement; header.frame_id: body frame name.
std_msgs/Header header

# Roll angle [rad], positive starboard down.
float64 roll

# Variance of roll [rad^2]. 0 if unknown.
float64 variance
