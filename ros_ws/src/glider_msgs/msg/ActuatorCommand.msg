# Actuator command (control inputs of Leonard and Graver 2001, longitudinal plane).
#
# Body frame: x (e1) forward along the long axis, z (e3) down.

# header.stamp: time the command was computed.
std_msgs/Header header

# Force applied to the movable point mass along body e1 [N].
float64 u1

# Force applied to the movable point mass along body e3 [N].
float64 u3

# Ballast pumping rate u4 = d(mb)/dt [kg/s], positive takes on water (heavier).
float64 u4
