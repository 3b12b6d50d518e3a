# Paper Fig. 10: open-loop step of the motor current 1.55 A -> 1.48 A (Table 1). The first 900 s settle the plant at
# 1.55 A from near its Table 1 temperature (151.26 K); the step is at t = 900 s.
name: fig10_current_step_1p55_1p48
description: "Fig. 10: open-loop current step 1.55 -> 1.48 A"
duration_s: 2700.0
time_mode: sim
initial_state: {cold_tip_k: 151.26, mode: "OFF"}
tc_script:
  - {at_s: 0.0, tc: open_loop_current_a, value: 1.55}
  - {at_s: 0.0, tc: mode, value: OPEN_LOOP}
  - {at_s: 900.0, tc: open_loop_current_a, value: 1.48}
plant: {sensor_noise: true, seed: 10}
record:
  topics: all
  csv_channels: [cold_tip_k, setpoint_k, filtered_setpoint_k, current_a, load_w, mode]
  plots: true
