# Flight observer for real glider logs (glider_estimator flight_observer): speed through the
# water from pitch, buoyancy change, density and depth. depth_std, accel_noise, trim_noise:
# what calibrate_flight --observer-params derives from the first half of the gliderflight data
# (the depth's own spread, the slow depth-rate residual, the legs' trims; docs/real_gliders.md).
# Use: ros2 run glider_estimator flight_observer --ros-args --params-file <this file>
/**/flight_observer:
  ros__parameters:
    use_sim_time: true
    vehicle_file: ""          # calibrated vehicle YAML (empty: the shipped shallow Slocum)
    depth_std: 0.052          # [m] depth noise: sensor, timing jitter, waves
    accel_noise: 0.0015       # [m/s/sqrt(s)] white acceleration noise on v1, v3
    trim_noise: 0.00021       # [kg/sqrt(s)] random walk of the net-buoyancy trim
    trim_std: 0.05            # [kg] initial trim uncertainty
    speed_rel_std: 0.037      # relative speed error of the glide angle model (1 deg prior)
    surface_depth: 0.5        # [m] shallower: at the surface, not flying
    surface_speed_std: 0.17   # [m/s] v1 about rest at the surface (it may leave at any time)
    max_step: 1.0             # [s] longest RK4 step (at least 0.05)
    max_gap: 600.0            # [s] a depth further after the estimate starts the filter
                              # again; further before it, a second one confirms; inputs
                              # further before are refused, further after held for a start
    pitch_rate: true          # use the rate of successive pitch samples
    max_pitch_rate_gap: 30.0  # [s]
    body_frame: base_link_frd # pitch, buoyancy change
    world_frame: map_ned      # depth, density
    history_depth: 1000       # estimates a subscriber may fall behind (replay: the log's depth count)
