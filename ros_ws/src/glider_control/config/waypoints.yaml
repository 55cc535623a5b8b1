# Every node's settings of the waypoint (box) mission, on top of each node's own file:
# the Slocum (rudder) in 3-D, a sea surface, a uniform current of 0.15 m/s towards 045 deg
# (across every leg of the box at 45 deg), GPS with a 60 s time to first fix; the onboard
# settings of the sawtooth (extended observer, integral action) plus navigation and heading
# control. The step is 0.5 s (2 Hz sensors and control: the Slocum is slow; its real cycle
# is 4 s), so the transitions' mass servo runs at 1 rad/s.
/**/simulator:
  ros__parameters:
    vehicle_file: slocum
    model: 3d
    step: 0.5
    substep: 0.1
    duration: 30000.0
    initial:
      float: true
      heading: 0.0
    surface: {enabled: true, hull_radius: 0.107}   # Slocum: 21.3 cm hull diameter
    current:
      depths: [0.0]
      north: [0.10606601717798213]                 # 0.15 m/s towards 045 deg
      east: [0.10606601717798213]
      drift: [0.0, 0.0]
    sensors:
      pitch: {rate: 2.0}
      moving_mass: {rate: 2.0}
      ballast: {rate: 2.0}
      depth: {rate: 2.0}
      heading: {rate: 2.0}
      roll: {rate: 2.0}
      position_fix: {rate: 1.0, noise: 2.0, max_depth: 0.5, ttff: 60.0}
/**/observer:
  ros__parameters:
    vehicle_file: slocum
    model: extended
    noise_period: 0.5
    state_noise: [0.0, 0.0, 0.0, 0.0, 0.003, 0.003, 0.0, 0.0, 0.0, 0.0, 0.0]
    glide_path: {angle: -26.0, speed: 0.35}
    initial: {float: true}
    surface: {enabled: true, hull_radius: 0.107}
    navigation: {enabled: true}
/**/controller:
  ros__parameters:
    vehicle_file: slocum
    period: 0.5
    enable_time: 0.0
    glide_path: {angle: -26.0, speed: 0.35}
    lqr:
      integral: [1.0, 1.0]
    transition: {servo_frequency: 1.0}
    heading: {enabled: true, max_angle: 25.0, crab: true}   # the Slocum fin's 25 deg
/**/mission:
  ros__parameters:
    vehicle_file: slocum
