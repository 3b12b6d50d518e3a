# Paper Fig. 9: open-loop step of the motor current 1.69 A -> 1.83 A (Table 1). The first 900 s settle the plant at
# 1.69 A from near its Table 1 temperature (144.66 K); the step is at t = 900 s.
name: fig9_current_step_1p69_1p83
description: "Fig. 9: open-loop current step 1.69 -> 1.83 A"
duration_s: 2700.0
time_mode: sim
initial_state: {cold_tip_k: 144.66, mode: "OFF"}
tc_script:
  - {at_s: 0.0, tc: open_loop_current_a, value: 1.69}
  - {at_s: 0.0, tc: mode, value: OPEN_LOOP}
  - {at_s: 900.0, tc: open_loop_current_a, value: 1.83}
plant: {sensor_noise: true, seed: 9}
record:
  topics: all
  csv_channels: [cold_tip_k, setpoint_k, filtered_setpoint_k, current_a, load_w, mode]
  plots: true
