# A 3-yo sawtooth for ROGUE between 2 m and 30 m at +-30 deg, 0.30 m/s, then up to the
# surface for a GPS fix. Check it with: python -m glider_control.mission <this file>
dive_angle: -30.0     # [deg]
climb_angle: 30.0     # [deg]
speed: 0.3            # [m/s]
rp3: .nan             # [m] NaN: the vehicle's nominal r_p3
top_depth: 2.0        # [m]
bottom_depth: 30.0    # [m]
yos: 3
surface: true
surface_depth: 0.3    # [m]
