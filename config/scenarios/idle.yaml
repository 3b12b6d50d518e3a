# The graph idling at 300 K in OFF for two simulated hours, nothing scripted: for driving it from outside with
# `cryocooler tc` / `cryocooler tc --script` (README "Telecommands and telemetry"). Run it paced, e.g. --rate 20.
name: idle
description: "Idle graph for interactive telecommands: OFF at 300 K, 2 h"
duration_s: 7200.0
time_mode: sim
initial_state: {cold_tip_k: 300.0, mode: "OFF"}
plant: {sensor_noise: true, seed: 5}
record:
  topics: all
  csv_channels: [cold_tip_k, setpoint_k, filtered_setpoint_k, current_a, load_w, mode]
  plots: true
