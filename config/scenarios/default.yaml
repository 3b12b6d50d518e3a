# README command (1): cool-down from 300 K, hand-over to closed loop at the imaging set-point with the 2-DOF PI
# (Kp 10, Ki 0.3, a 0.98), then the paper's three 45 s load pulses (Table 2: 118.8, 220.5, 330 mW), ~1 h.
# The gateway's COOLDOWN mode hands over to IMAGING by itself once the cold tip is near the set-point.
name: default
description: "Cool-down from 300 K, 2-DOF closed loop at 145 K, the paper's 45 s load pulses"
duration_s: 3600.0
time_mode: sim
initial_state: {cold_tip_k: 300.0, mode: "OFF"}
tc_script:
  - {at_s: 0.0, tc: controller, value: 2dof}
  - {at_s: 0.0, tc: kp, value: 10.0}
  - {at_s: 0.0, tc: ki, value: 0.3}
  - {at_s: 0.0, tc: setpoint_k, value: 145.0}
  - {at_s: 0.0, tc: mode, value: COOLDOWN}
load:
  - {at_s: 2100.0, profile: table2_pulse_118p8mw}
  - {at_s: 2600.0, profile: table2_pulse_220p5mw}
  - {at_s: 3100.0, profile: table2_pulse_330mw}
plant: {sensor_noise: true, seed: 1}
record:
  topics: all
  csv_channels: [cold_tip_k, setpoint_k, filtered_setpoint_k, current_a, load_w, mode]
  plots: true
