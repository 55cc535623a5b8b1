# Desired steady glide path (the equilibrium the controller regulates to).
#
# Inertial frame: x horizontal, z positive down. Following Leonard and Graver 2001 the
# glide angle is measured from the horizontal with a NEGATIVE value for a downward glide
# (e.g. -30 deg = -0.5236 rad is a downward glide).

# Modes: GLIDE flies the glide path; FLOAT holds the glider at the surface (ballast at
# its most buoyant, the moving mass at its float setting; xi_d and v_d are ignored).
uint8 GLIDE=0
uint8 FLOAT=1

# header.stamp: time the path was set.
std_msgs/Header header

# Desired glide angle xi_d [rad], negative = downward.
float64 xi_d

# Desired speed along the glide path v_d [m/s].
float64 v_d

# Desired position of the movable mass along body e3 (down) rp3_d [m].
float64 rp3_d

# GLIDE (default) or FLOAT.
uint8 mode
