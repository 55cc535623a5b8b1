# A Slocum electric glider with rudder: masses and hydrodynamic coefficients of Bhatta
# (2006), as tabulated by Mahmoudian, Geisbert and Woolsey (2010), "Approximate analytical
# turning conditions for underwater gliders", IEEE JOE 35(1); the rudder coefficients are
# estimated from the fin's geometry. Sources, the sign of K_beta and the chosen values are
# in docs/vehicles.md.
name: Slocum
m: 50.0         # [kg] displaced fluid
m_h: 40.0       # [kg] hull
m_bar: 9.0      # [kg] moving mass (battery pack)
m_f1: 5.0       # [kg] added mass along e1
m_f3: 70.0      # [kg] added mass along e3
J2: 12.0        # [kg m^2] pitch inertia, body plus added
K_D0: 2.15      # [N (s/m)^2] drag
K_D: 25.0       # [N (s/m)^2 / rad^2]
K_L0: 0.0       # [N (s/m)^2] lift
K_L: 132.5      # [N (s/m)^2 / rad]
K_M0: 0.0       # [N m (s/m)^2] pitch moment
K_M: -100.0     # [N m (s/m)^2 / rad]
g: 9.81
actuators:
  mb_min: 0.75       # [kg] chosen: +-0.25 kg about neutral (1 kg), a 200 m pump's range
  mb_max: 1.25       # [kg]
  u4_max: 0.01       # [kg/s] chosen
  rp1_min: -0.05     # [m] chosen battery travel
  rp1_max: 0.05      # [m]
  rp3_min: 0.049     # [m] the battery does not move along e3: this band around its
  rp3_max: 0.051     # [m] offset only satisfies the planar schema
  rp3_nominal: 0.05  # [m] offset of the battery below the e1 axis
  u1_max: 20.0       # [N] chosen
  u3_max: 20.0       # [N] chosen

# Operating envelope (glider_ros.validation): the 1000 m Slocum, gliding below 1 m/s.
envelope:
  depth_max: 1000.0  # [m]
  speed_max: 1.0     # [m/s]
three_d:
  m_f2: 60.0         # [kg] added mass along e2
  J1: 4.0            # [kg m^2] roll inertia, body plus added
  J3: 11.0           # [kg m^2] yaw inertia, body plus added
  K_beta: -20.0      # [N (s/m)^2 / rad] side force (the source prints +20; docs/vehicles.md)
  K_MR: -1.0         # [N m (s/m)^2 / rad] roll moment from sideslip (the source: -60;
                     # chosen from real Slocum logs' roll per fin angle, docs/vehicles.md)
  K_p: -20.0         # [N m s (s/m)^2 / rad] roll damping
  K_q: -60.0         # [N m s (s/m)^2 / rad] pitch damping
  K_MY: 100.0        # [N m (s/m)^2 / rad] yaw moment from sideslip
  K_r: -20.0         # [N m s (s/m)^2 / rad] yaw damping
  translate_e3: false
  rudder:            # estimated from the fin (docs/vehicles.md)
    angle_max: 0.4363  # [rad] 25 deg
    rate_max: 0.1      # [rad/s] chosen
    K_SF_delta: -4.4   # [N (s/m)^2 / rad] side force: K_MY_delta K_beta / K_MY (docs)
    K_MY_delta: 22.0   # [N m (s/m)^2 / rad] yaw moment (to starboard for delta > 0)
