# Sensor fault 'stuck': the diode readout freezes at its last value (a stuck converter).
# Closed loop at 145 K (2-DOF, hand-over from COOLDOWN within seconds), the fault from t = 150 s for 30 s, then
# clear_safe and a new COOLDOWN if a health check put the cooler in SAFE (both TCs are refused, and the script
# goes on, when it did not). Watch: `cryocooler run fault_stuck` (plots and events in the run folder);
# the fault matrix is docs/faults.md; test/test_reliability_sensor_faults.py runs this file.
name: fault_stuck
description: "Sensor fault stuck at 150 s for 30 s during IMAGING at 145 K"
duration_s: 330.0
time_mode: sim
initial_state: {cold_tip_k: 146.0, mode: "OFF"}
tc_script:
  - {at_s: 0.0, tc: setpoint_k, value: 145.0}
  - {at_s: 0.0, tc: mode, value: COOLDOWN}
  - {at_s: 190.0, tc: clear_safe, on_reject: continue}
  - {at_s: 191.0, tc: mode, value: COOLDOWN, on_reject: continue}
plant:
  sensor_noise: true
  seed: 5
  parameters:
    fault.sensor: stuck
    fault.start_s: 150.0
    fault.duration_s: 30.0
record:
  topics: all
  csv_channels: [cold_tip_k, setpoint_k, filtered_setpoint_k, current_a, load_w, mode]
  plots: true
