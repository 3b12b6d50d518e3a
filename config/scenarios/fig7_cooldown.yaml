# Paper Fig. 7: start-up cool-down from 300 K at a constant drive (paper: 7.27 W input power, ~20 min).
# Open loop at 1.83 A: replace with the current the calibrated plant needs for 7.27 W at 300 K
# (cryocooler_ros.model.validation.cooldown_current_a) if it differs.
name: fig7_cooldown
description: "Fig. 7: open-loop cool-down from 300 K at constant current"
duration_s: 2400.0
time_mode: sim
initial_state: {cold_tip_k: 300.0, mode: "OFF"}
tc_script:
  - {at_s: 0.0, tc: open_loop_current_a, value: 1.83}
  - {at_s: 0.0, tc: mode, value: OPEN_LOOP}
plant: {sensor_noise: false}
record:
  topics: all
  csv_channels: [cold_tip_k, setpoint_k, filtered_setpoint_k, current_a, load_w, mode]
  plots: true
