# Course over the ground that a waypoint mission asks for (the heading controller adds the
# crab angle against the estimated depth-averaged current).

# header.stamp: time the course was set; header.frame_id: inertial frame name (map_ned).
std_msgs/Header header

# Course [rad], clockwise from north (map_ned yaw of the track over the ground).
float64 course

# False: no heading control (rudder and roll mass held at zero).
bool active
