# Seawing, the glider of the Shenyang Institute of Automation, as modelled by Zhang, Yu,
# Zhang and Zhang (2013), "Spiraling motion of underwater gliders: modeling, analysis, and
# experimental results", Ocean Engineering 60, 1-13: masses (their Table 1) and CFD
# hydrodynamic coefficients (their Table 3), as transcribed by two public re-implementations
# (the paper's tables were not available to us). Conversions to this model's keys, the sign
# of K_M0 and K_MY, and what the point-mass model leaves out are in docs/vehicles.md.
name: Seawing
m: 65.28        # [kg] displaced fluid (neutral with the static and the movable block)
m_h: 53.78      # [kg] static block 54.28 kg less 0.5 kg carried as ballast (see mb range)
m_bar: 11.0     # [kg] movable (sliding and rotating) block
m_f1: 1.48      # [kg] added mass along e1
m_f3: 65.92     # [kg] added mass along e3
J2: 33.67       # [kg m^2] pitch: static 15.27 + added 7.88 + movable block 10.16 + offset
K_D0: 7.19      # [N (s/m)^2] drag
K_D: 386.29     # [N (s/m)^2 / rad^2]
K_L0: -0.36     # [N (s/m)^2] lift
K_L: 440.99     # [N (s/m)^2 / rad]
K_M0: 0.28      # [N m (s/m)^2] pitch moment
K_M: -65.84     # [N m (s/m)^2 / rad]
g: 9.81
actuators:
  mb_min: 0.0        # [kg] net buoyancy -0.5 kg (Zhang's m_b = mb - 0.5)
  mb_max: 1.0        # [kg] net buoyancy +0.5 kg
  u4_max: 0.005      # [kg/s] chosen
  rp1_min: 0.3516    # [m] travel of the movable block along e1
  rp1_max: 0.4516    # [m]
  rp3_min: 0.013     # [m] the block does not move along e3: this band around its
  rp3_max: 0.015     # [m] eccentricity only satisfies the planar schema
  rp3_nominal: 0.014 # [m] eccentricity R_r of the rotating block
  u1_max: 20.0       # [N] chosen
  u3_max: 20.0       # [N] chosen

# Operating envelope (glider_ros.validation): chosen, not from the paper.
envelope:
  depth_max: 1000.0  # [m]
  speed_max: 1.0     # [m/s]
three_d:
  m_f2: 49.58        # [kg] added mass along e2
  J1: 1.1506         # [kg m^2] roll: 0.60 + added 0.53 + block 0.02 + offset
  J3: 26.0297        # [kg m^2] yaw: 15.32 + added 10.18 + block 0.17 + offset
  K_beta: -115.65    # [N (s/m)^2 / rad] side force
  K_MR: -58.27       # [N m (s/m)^2 / rad] roll moment from sideslip
  K_p: -19.83        # [N m s (s/m)^2 / rad] roll damping
  K_q: -205.64       # [N m s (s/m)^2 / rad] pitch damping
  K_MY: 34.10        # [N m (s/m)^2 / rad] yaw moment from sideslip
  K_r: -389.30       # [N m s (s/m)^2 / rad] yaw damping
  hull_cg: [-0.0821568, 0.0, 0.0032297]  # [m] 54.28 kg at (-0.0814, 0, 0.0032) m
  D_f: [[0.0, 0.0, 0.0], [0.0, 0.0, 2.57], [0.0, 3.61, 0.0]]  # [kg m] added-mass coupling
  translate_e3: false
  roll_mass:         # the block rotates about e1: gamma here is minus Zhang's gamma
    angle_max: 1.5708  # [rad] 90 deg
    rate_max: 0.1      # [rad/s] chosen
