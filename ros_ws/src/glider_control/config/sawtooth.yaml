# Onboard settings for sawtooth (yo) missions, on top of observer.yaml and controller.yaml:
# give it after them, e.g.
#   ros2 run glider_estimator observer --ros-args --params-file <observer.yaml> \
#       --params-file <this file>
#   ros2 run glider_control controller --ros-args --params-file <controller.yaml> \
#       --params-file <this file>
# The extended observer: the linear one, about a single glide, loses the vehicle in the
# dive-to-climb turns (tests/test_mission.py). For a vehicle that may differ from its file
# (by 20 % in drag, lift, pitch moment and added mass, tests/test_sawtooth_cores.py):
# process noise on v1 and v3, since the hydrodynamic forces are uncertain, and integral
# action on the speed and r_p3 errors. The band that flies is narrow: 0.002-0.005 m/s/sqrt(s)
# of state noise (0.007 loses the vehicle in the turns).
/**/observer:
  ros__parameters:
    model: extended
    # x, z, theta, omega2, v1, v3, rp1, rp3, pp1, pp3, mb [SI/sqrt(s)]
    state_noise: [0.0, 0.0, 0.0, 0.0, 0.003, 0.003, 0.0, 0.0, 0.0, 0.0, 0.0]
/**/controller:
  ros__parameters:
    enable_time: 0.0              # [s] the LQR flies from the start
    lqr:
      integral: [1.0, 1.0]        # weights of int(V - V_d), int(rp3 - rp3_d)
