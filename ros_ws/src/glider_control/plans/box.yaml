# The box mission of issue 16: four legs of 1 km (north, east, south, west) from the start at
# (0, 0), yos between 5 m and 100 m at +-26 deg, 0.35 m/s, surfacing every 2 yos, capture
# radius 50 m; it starts floating (GPS fixes, the first current estimate from the surface
# drift). Check it with: python -m glider_control.mission <this file> --vehicle slocum
start_at_surface: true
surface:
  depth: 0.5            # [m] the last climb of a surfacing ends here
  time: 120.0           # [s] at the surface after the first fix
  max_time: 1200.0      # [s] dive anyway without a fix
defaults:
  capture_radius: 50.0  # [m]
  top_depth: 5.0        # [m]
  bottom_depth: 100.0   # [m]
  dive_angle: -26.0     # [deg]
  climb_angle: 26.0     # [deg]
  speed: 0.35           # [m/s]
  surface_every: 2      # yos
waypoints:
  - {name: A, x: 1000.0, y: 0.0}
  - {name: B, x: 1000.0, y: 1000.0}
  - {name: C, x: 0.0, y: 1000.0}
  - {name: D, x: 0.0, y: 0.0}
