# A short closed-loop scenario for integration tests: start near the operating point, 2-DOF closed loop,
# a set-point step and one 45 s load pulse, 10 simulated minutes.
name: smoke_short
description: "10 min: 2-DOF closed loop at 145 K, step to 143 K, 220.5 mW pulse"
duration_s: 600.0
time_mode: sim
initial_state: {cold_tip_k: 146.0, mode: "OFF"}
tc_script:
  - {at_s: 0.0, tc: setpoint_k, value: 145.0}
  - {at_s: 0.0, tc: mode, value: COOLDOWN}
  - {at_s: 300.0, tc: setpoint_k, value: 143.0}
load:
  - {at_s: 560.0, profile: table2_pulse_220p5mw}
plant: {sensor_noise: true, seed: 3}
record:
  topics: all
  csv_channels: [cold_tip_k, setpoint_k, filtered_setpoint_k, current_a, load_w, mode]
  plots: true
