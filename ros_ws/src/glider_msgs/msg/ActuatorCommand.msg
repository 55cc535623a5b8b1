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

# Turning actuators of the 3-D simulator (0 by default: straight ahead; a planar vehicle
# ignores them). Settings, moved by the vehicle at its rate limits.

# Rotation of the moving mass about body e1 (roll mass) [rad], positive to starboard.
float64 roll_angle

# Rudder angle [rad], positive turns to starboard.
float64 rudder
