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
