# ROGUE, the laboratory-scale glider of Leonard and Graver (2001), section III-C.
# Keys and units follow the paper; K_L0 and K_M0 are zero for ROGUE (symmetric about e1-e2).
name: ROGUE
m: 11.22      # [kg] mass of the displaced fluid
m_h: 8.22     # [kg] uniformly distributed hull mass
m_bar: 2.0    # [kg] movable point mass
m_f1: 2.0     # [kg] added mass along body e1
m_f3: 14.0    # [kg] added mass along body e3
J2: 0.1       # [kg m^2] total pitch inertia (body plus added)
K_D0: 18.0    # [N (s/m)^2] drag at zero angle of attack
K_D: 109.0    # [N (s/m)^2 / rad^2] drag growth with alpha^2
K_L0: 0.0     # [N (s/m)^2] lift at zero angle of attack
K_L: 306.0    # [N (s/m)^2 / rad] lift slope
K_M0: 0.0     # [N m (s/m)^2] pitch moment at zero angle of attack
K_M: -36.5    # [N m (s/m)^2 / rad] pitch moment slope
g: 9.81       # [m/s^2]

# Actuator limits. The paper gives none for ROGUE; these bound its Table II glides with margin.
actuators:
  mb_min: 0.0        # [kg] ballast tank empty
  mb_max: 2.0        # [kg] ballast tank full
  u4_max: 0.05       # [kg/s] pump rate magnitude (the LQR of section IV asks up to 0.2)
  rp1_min: -0.10     # [m] moving-mass travel along e1
  rp1_max: 0.10      # [m]
  rp3_min: 0.0       # [m] moving-mass travel along e3
  rp3_max: 0.08      # [m]
  rp3_nominal: 0.04  # [m] default vertical moving-mass position for glide design
  u1_max: 5.0        # [N] magnitude of u1 = dP_p1/dt
  u3_max: 5.0        # [N] magnitude of u3 = dP_p3/dt

# Operating envelope: the bounds that inputs are checked against (glider_ros.validation).
# ROGUE was a tank vehicle and the paper rates it for no depth: 6000 m bounds the simulated
# runs (a 20,000 s dive at 30 deg and 0.3 m/s ends near 3000 m); its glides are < 0.6 m/s.
envelope:
  depth_max: 6000.0  # [m]
  speed_max: 1.0     # [m/s]

# The 3-D model (glider_dynamics.model3d). The paper gives only the vertical-plane
# parameters; these are chosen, with the reasoning in docs/vehicles.md.
three_d:
  m_f2: 4.66         # [kg] Lamb's ellipsoid with the paper's m_f1, m_f3 and volume
  J1: 0.031          # [kg m^2] roll inertia: ellipsoid J1 scaled by J2 / J2(ellipsoid)
  J3: 0.073          # [kg m^2] yaw inertia: likewise
  K_beta: -46.2      # [N (s/m)^2 / rad] side force: Slocum's scaled by K_L (306 / 132.5)
  K_MR: -21.9        # [N m (s/m)^2 / rad] roll moment from sideslip: Slocum's scaled by K_M
  K_p: -2.3          # [N m s (s/m)^2 / rad] roll damping: Slocum's scaled by K_M and length
  K_q: 0.0           # [N m s (s/m)^2 / rad] no pitch damping, as in the paper's model
  K_MY: 36.5         # [N m (s/m)^2 / rad] yaw moment from sideslip: Slocum's scaled by K_M
  K_r: -2.3          # [N m s (s/m)^2 / rad] yaw damping, as K_p
  translate_e3: true # the paper's two-axis moving mass
  roll_mass:         # chosen: the moving mass also rotates about e1 (as a Seaglider's)
    angle_max: 0.7854  # [rad] 45 deg
    rate_max: 0.1      # [rad/s]
