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

# The moving mass: FORCE (default) drives it by u1 and u3; HOLD has the vehicle's own
# position servo hold it at (rp1, rp3) [m] relative to the body (a lead screw's position
# command: the floating glider's, docs/navigation.md), and u1, u3 are ignored. The 3-D
# simulator holds e1 at rp1 and keeps e2, e3 at the roll-mass setting.
uint8 FORCE=0
uint8 HOLD=1
uint8 mass_mode

# Held position of the movable mass along body e1 [m] (HOLD only).
float64 rp1

# Held position of the movable mass along body e3 [m] (HOLD only; the planar plant's).
float64 rp3
