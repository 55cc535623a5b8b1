# A made-up, larger glider (not ROGUE) with a cambered hull: K_L0 and K_M0 nonzero.
name: testglider
m: 52.0
m_h: 40.0
m_bar: 9.0
m_f1: 5.0
m_f3: 60.0
J2: 8.0
K_D0: 7.0
K_D: 45.0
K_L0: 1.5
K_L: 130.0
K_M0: 0.2
K_M: -20.0
g: 9.80665
actuators:
  mb_min: 1.0
  mb_max: 6.0
  u4_max: 0.05
  rp1_min: -0.10
  rp1_max: 0.10
  rp3_min: 0.0
  rp3_max: 0.08
  rp3_nominal: 0.03
  u1_max: 20.0
  u3_max: 20.0
