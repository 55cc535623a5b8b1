# Shallow (200 m) Slocum glider, from the published parameters of gliderflight 1.2.1
# (Merckelbach, Berger, Carpenter, Bolding 2019, "A dynamic flight model for Slocum gliders
# and implications for turbulence microstructure measurements", J. Atmos. Oceanic Technol.
# 36, 281-296), mapped to the coefficients of Leonard and Graver (2001). Every value and its
# source: docs/real_gliders.md. Trim constants (m_h, K_D0) are what `calibrate_flight`
# refits from the depth rate of a calibration window.
#
# Volume-pump convention: the paper's ballast tank holds mb = rho (dV_max - dV) for a pump
# volume dV in [-dV_max, dV_max] (dV_max = mb_max / (2 rho0) = 260 cc); m is the water
# displaced with the pump fully out, rho0 (V_g + dV_max), V_g = 70 / 1004 m^3.
name: slocum_shallow
rho0: 1004.0       # [kg/m^3] reference density of m and the K's (gliderflight rho0, Baltic)
epsilon: 5.0e-10   # [1/Pa] hull compressibility (gliderflight default)
m: 70.26104        # [kg] rho0 (V_g + dV_max), V_g = 70/1004 m^3 (gliderflight Vg)
m_h: 61.0          # [kg] m_g - m_bar with glider mass m_g = 70 kg (gliderflight mg)
m_bar: 9.0         # [kg] pitch battery (assumed; splits m_g, unused with measured pitch)
m_f1: 14.0         # [kg] k1 m_g, k1 = 0.2 (gliderflight DynamicGliderModel)
m_f3: 68.6         # [kg] k2 m_g, k2 = 0.98 (gliderflight example and JTECH paper)
J2: 14.0           # [kg m^2] rough: 70 kg over 1.5 m (unused with measured pitch)
K_D0: 7.53         # [N (s/m)^2] 1/2 rho0 S Cd0, S = 0.1 m^2, Cd0 = 0.15
K_D: 527.1         # [N (s/m)^2 / rad^2] 1/2 rho0 S Cd1, Cd1 = 10.5
K_L0: 0.0          # [N (s/m)^2]
K_L: 378.22        # [N (s/m)^2 / rad] 1/2 rho0 S (aw + ah), ah = 3.8, aw = 3.734 (AR 7, 43 deg)
K_M0: 0.0          # [N m (s/m)^2]
K_M: -37.8         # [N m (s/m)^2 / rad] assumed -0.1 m x K_L (unused with measured pitch)
g: 9.81            # [m/s^2]
actuators:
  mb_min: 0.0        # [kg] pump fully out (dV = +260 cc)
  mb_max: 0.52208    # [kg] pump fully in (dV = -260 cc): 2 rho0 dV_max
  u4_max: 0.01       # [kg/s] about 10 cc/s (shallow pump; assumed)
  rp1_min: -0.0254   # [m] battery travel +-1 inch (m_battpos of the logs)
  rp1_max: 0.0254    # [m]
  rp3_min: 0.0       # [m]
  rp3_max: 0.02      # [m]
  rp3_nominal: 0.01  # [m] (assumed)
  u1_max: 5.0        # [N]
  u3_max: 5.0        # [N]

# Operating envelope (glider_ros.validation): the 200 m Slocum, gliding below 1 m/s.
envelope:
  depth_max: 200.0   # [m]
  speed_max: 1.0     # [m/s]
