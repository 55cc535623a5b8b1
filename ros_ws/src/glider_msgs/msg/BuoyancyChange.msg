# Volume the buoyancy engine (oil pump) adds to the hull, e.g. a Slocum's
# m_ballast_pumped or m_de_oil_vol converted from cc.

# header.stamp: time of the measurement; header.frame_id: body frame name.
std_msgs/Header header

# Added volume dV [m^3]: positive makes the glider more buoyant, 0 is the pump's neutral.
float64 volume

# Variance of volume [m^6]. 0 if unknown.
float64 variance
