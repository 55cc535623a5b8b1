# The observer's horizontal navigation: dead-reckoned position, heading and the
# depth-averaged current (DAC) it uses.
#
# Frame map_ned: x north, y east, z down. Heading clockwise from north.

# header.stamp: time of validity; header.frame_id: inertial frame name.
std_msgs/Header header

# Dead-reckoned position [m] (reset at each GPS fix).
float64 x
float64 y
float64 z

# Variances of x and y [m^2].
float64 variance_x
float64 variance_y

# Filtered heading [rad] and its rate [rad/s].
float64 heading
float64 heading_rate

# Variance of heading [rad^2].
float64 variance_heading

# Measured roll [rad].
float64 roll

# Horizontal speed through the water [m/s] (from the estimated body velocity).
float64 speed

# Depth-averaged current in use, north and east [m/s]; current_valid false before the
# first estimate.
float64 current_x
float64 current_y
bool current_valid

# GPS fixes taken so far [count], and whether the glider is at the surface.
uint32 fixes
bool at_surface
