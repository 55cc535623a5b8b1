# Compass heading of the glider (e.g. a Slocum's m_heading).
#
# Frames: the heading is the rotation of the body x axis (e1, forward) about the local
# vertical (down), from north towards east (REP-105 map_ned yaw).

# header.stamp: time of the measurement; header.frame_id: body frame name.
std_msgs/Header header

# Heading [rad] in [0, 2 pi), clockwise seen from above, 0 = north.
float64 heading

# Variance of heading [rad^2]. 0 if unknown.
float64 variance
