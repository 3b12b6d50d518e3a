# Plant (cryocooler physics) parameters, node `plant_simulator`. ROS 2 params-file format.
# Declared in cryocooler_ros/model/params.py (PLANT_PARAMS); see docs/plant_model.md.
# Values marked "calibrated" are written by scripts/calibrate_plant.py (do not edit by hand; re-run the script);
# the paper's nominal value (or "not given") is in the comment next to each. 8 fitted plant values in all (4 shape
# Table 1: coil length, bore, radiative base load eps*A (cold_tip.leak_model radiation; A_s with linear), regenerator
# hA; 4 more for Table 2, the Fig. 7 cool-down and the Table 3 disturbance peaks: C_E, R, C_M, G_m; plus the
# controller's drive.gain_a_per_unit in controller.yaml); the fit keeps the load line fold-free and the input power
# <= 15 W at the Table 1 points (docs/plant_model.md).
plant_simulator:
  ros__parameters:
    motor:
      moving_mass_kg: 1.0                 # paper: cylinder mass 1 kg
      damping_n_s_per_m: 0.116            # paper: 0.116 N s/m
      spring_n_per_m: 40000.0             # paper: 40000 N/m
      flux_density_t: 0.25                # paper: 0.25 T
      coil_length_m: 204.304               # calibrated; paper: not given
      coil_resistance_ohm: 4.73518            # calibrated (bounds 1-6 ohm); paper: not given
    drive:
      frequency_hz: 50.0                  # paper: 50 Hz operating cycle
      max_current_a: 3.0                  # accepted coil-current amplitude range [0, max]
      max_load_w: 10.0                    # accepted detector-load range [0, max]
      max_stroke_m: 0.0018                # over-stroke protection: stroke amplitude limit, 90 % of the 2 mm compression gap
    cycle:
      charge_pressure_pa: 2.0e+06         # paper: operating pressure 20 bar
      charge_temperature_k: 300.0         # paper: cycle starts at room temperature 300 K
      compressor_bore_m: 0.0373025           # calibrated; paper: not given
      compressor_length_m: 0.06           # paper: length of compressor 0.06 m (travel limit: stroke < half of it)
      compression_gap_m: 0.002            # assumed; paper: not given (mean clearance + transfer line)
      expander_length_m: 0.082            # paper: length of expander 0.082 m
      expander_diameter_m: 0.013          # paper: diameter of expander 0.013 m
      expansion_gap_m: 0.005              # assumed; paper: not given
      displacer_stroke_ratio: 1.0         # nominal 1 (expander stroke = compressor stroke)
      phase_angle_deg: 90.0               # textbook value; paper: not given
      gas_constant_j_per_mol_k: 8.314462618
      gas_cp_j_per_mol_k: 20.786          # helium, 5/2 R
    regenerator:
      effectiveness: 0.98                 # paper: 0.98 (used by effectiveness_model constant)
      effectiveness_model: ntu            # constant | ntu (eps = NTU/(1+NTU), NTU = hA/(2 f n c_p))
      film_conductance_w_per_k: 21.9465      # calibrated; matrix-gas hA (ntu model); paper: eps = 0.98 only
      porosity: 0.6                       # assumed; paper: not given
      matrix_heat_capacity_j_per_k: 20.0  # assumed; paper: not given (only the per-cycle matrix swing uses it)
    cold_tip:
      heat_capacity_j_per_k: 1.49046          # calibrated; paper: not given (issue hint: 2.6-3.5 J/K for C_E + C_M)
      mount_heat_capacity_j_per_k: 1.05866    # calibrated; paper: not given; detector-mount node (0 = single node)
      mount_conductance_w_per_k: 2.27659      # calibrated; paper: not given; tip node <-> mount node
      h_w_per_m2_k: 50.481                # paper: 50.481 W/m^2 K
      leak_area_m2: 0.000126784           # linear model only (previous calibration); nominal pi*d*L of the expander = 3.349e-03 m^2
      leak_model: radiation               # linear (paper eq 7: h*A_s*(T_ab - T_E)) | radiation (sigma*epsA*(T_ab^4 - T_E^4), vacuum dewar)
      radiation_emissivity_area_m2: 0.00214962  # calibrated; emissivity x cold area; nominal: not given (pi*d*L = 3.349e-03 m^2 is the finger alone)
      ambient_k: 300.0                    # paper: 300 K
      initial_k: 300.0
    hot_tip:
      rejection_conductance_w_per_k: 2.0  # assumed; paper: not given
      heat_capacity_j_per_k: 50.0         # assumed; paper: not given
    sensor:
      mount_time_constant_s: 3.0          # assumed (diode mount lag); paper: not given
      excitation_a: 1.0e-05               # DT-670 curve: 10 uA
      curve_file: dt670_curve.csv
      noise_enabled: true
      noise_rms_v: 2.0e-05                # 20 uV rms, about 10 mK at 150 K
      adc_bits: 16
      adc_full_scale_v: 2.0
      seed: 670
    simulation:
      max_step_s: 0.6                     # s, fast-path (ETDRK4) sub-step cap: one sub-step per 0.6 s graph advance (docs/plant_model.md, Numerics)
      max_dt_s: 3600.0
    validation:
      cooldown_input_power_w: 7.27        # paper Fig. 7
      cooldown_band_k: 1.0                # cool-down ends within this of the final temperature (our choice)
      pulse_duration_s: 45.0              # paper Table 2
