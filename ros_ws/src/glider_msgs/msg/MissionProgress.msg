# Progress of a waypoint mission.

# header.stamp: time of the report; header.frame_id: inertial frame name (map_ned).
std_msgs/Header header

# Leg number (1 = towards the first waypoint; 0 before the start) and its waypoint's name.
uint32 leg
string waypoint

# Phase: dive, climb, surface (climbing to it), float (at it, waiting for fixes), done.
string phase

# Estimated distance to the waypoint [m], its bearing [rad] (clockwise from north) and the
# cross-track distance from the leg's line [m] (positive: starboard of the track).
float64 distance_to_go
float64 bearing
float64 cross_track

# Estimated ground speed towards the waypoint [m/s] and time to go [s] (inf when the
# glider cannot make way).
float64 speed_made_good
float64 eta
