# Helical gear pair of Rezaei, Poursina & Rezaei (2021), Proc IMechE L, Table 1.
# The default rig of the gear crack monitor (see docs/model.md section 1).
#
# Units: SI throughout (m, kg, kg*m^2, N/m, W, Pa, Hz, s); angles in degrees, and only
# in keys ending in `_deg`. Speeds in rpm only in keys ending in `_rpm`.
# Standard full-depth teeth, no profile shift, standard centre distance.
gearbox_name: rezaei2021_table1
rig_id: rezaei2021-table1

tooth:
  normal_module: 3.0e-3          # m_n [m]
  normal_pressure_angle_deg: 20  # alpha_n
  helix_angle_deg: 15            # beta (pitch-cylinder helix angle)
  face_width: 20.0e-3            # b [m]
  addendum_coeff: 1.0            # tip radius r_a = r + addendum_coeff * m_n
  dedendum_coeff: 1.25           # root radius r_f = r - dedendum_coeff * m_n

material:                        # aluminium, same for pinion and gear
  youngs_modulus: 68.9e9         # E [Pa]
  poisson_ratio: 0.3             # nu [-]

pinion:                          # driver, input shaft
  teeth: 44
  bore_radius: 25.0e-3           # "internal radius" r_int [m], enters Sainsot's h_fi = r_f/r_int
  mass: 0.677                    # [kg]
  inertia: 1.774e-3              # polar moment [kg m^2] (Table 1 prints g m^2)
  bearing_radial_stiffness: 23.87e6   # K_py [N/m]
  bearing_axial_stiffness: 0.951e6    # K_pz [N/m]

gear:                            # driven, output shaft
  teeth: 59
  bore_radius: 30.0e-3
  mass: 1.259
  inertia: 5.808e-3
  bearing_radial_stiffness: 46.922e6  # K_gy [N/m]
  bearing_axial_stiffness: 2.079e6    # K_gz [N/m]

operation:
  pinion_speed_rpm: 1000.0       # n_p
  power: 2700.0                  # P [W]; T_p = P / Omega_p

model:
  preset: paper                  # paper: te_mode mesh, zeta 1; physical: kinematic, zeta 0.07
  te_mode: mesh                  # simulated TE signal: mesh (delta y dot) or kinematic (eq. 17)
  coupling: normal               # normal (corrected, model.md 4.3) or paper (as printed)
  mesh_damping_ratio: 1.0        # zeta_m (Table 1 cell read as 1)
  bearing_damping_ratio: 1.0     # zeta_b
  mesh_error_amplitude: 1.0e-5   # e0 [m]
  mesh_error_phase_deg: 0.0      # phi_e
  crack_path_angle_deg: 45.0     # upsilon, crack direction to the tooth centre line
  limit_line: parallel           # parallel or to_tip (model.md 2, crack model)
  contact_span_deg: null         # null: eps_gamma * w from the geometry; else override

encoder:                         # one per shaft, same type
  lines: 3600                    # pulses per revolution
  clock_hz: 80.0e6               # counter timer clock [Hz]
  clock_ppm: 37.0                # timer clock offset [ppm]
  jitter_s: 1.0e-9               # rms edge timing jitter [s]
  graduation_error: 0.0          # rms line-position error [rad]
  # index_offset_deg: 0.0        # pinion encoder index mark to tooth 1's reference, [0, 360); default 0
