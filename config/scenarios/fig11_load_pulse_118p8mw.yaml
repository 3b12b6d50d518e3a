# Paper Fig. 11 / Table 2: a 45 s load pulse of 118.8 mW in open loop. Table 2's peaks imply a start near 138.9 K
# (not the 151 K of the text): open loop at 1.83 A (Table 1: 139.47 K) is the closest paper operating point.
# The plant settles for 900 s, the pulse starts at t = 900 s.
name: fig11_load_pulse_118p8mw
description: "Fig. 11: 45 s, 118.8 mW load pulse in open loop at 1.83 A"
duration_s: 1800.0
time_mode: sim
initial_state: {cold_tip_k: 139.47, mode: "OFF"}
tc_script:
  - {at_s: 0.0, tc: open_loop_current_a, value: 1.83}
  - {at_s: 0.0, tc: mode, value: OPEN_LOOP}
load:
  - {at_s: 900.0, profile: table2_pulse_118p8mw}
plant: {sensor_noise: true, seed: 11}
record:
  topics: all
  csv_channels: [cold_tip_k, setpoint_k, filtered_setpoint_k, current_a, load_w, mode]
  plots: true
