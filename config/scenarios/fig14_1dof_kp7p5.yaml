# Paper Fig. 14 / Table 3: 1dof PI with Kp = 7.5, Ki = 0.3. Closed loop at 150 K (reached through COOLDOWN's
# hand-over), a set-point step 150 K -> 145 K at t = 900 s, then the 0.5 W disturbance of Table 3 (60 s, see
# config/loads/table3_disturbance_0p5w.yaml) at t = 1800 s. The same step and disturbance serve Figs 14-16.
name: fig14_1dof_kp7p5
description: "Fig. 14: 1dof Kp 7.5 Ki 0.3, set-point step 150 -> 145 K and 0.5 W disturbance"
duration_s: 2700.0
time_mode: sim
initial_state: {cold_tip_k: 150.0, mode: "OFF"}
tc_script:
  - {at_s: 0.0, tc: controller, value: 1dof}
  - {at_s: 0.0, tc: kp, value: 7.5}
  - {at_s: 0.0, tc: ki, value: 0.3}
  - {at_s: 0.0, tc: setpoint_k, value: 150.0}
  - {at_s: 0.0, tc: mode, value: COOLDOWN}
  - {at_s: 900.0, tc: setpoint_k, value: 145.0}
load:
  - {at_s: 1800.0, profile: table3_disturbance_0p5w}
plant: {sensor_noise: true, seed: 14}
record:
  topics: all
  csv_channels: [cold_tip_k, setpoint_k, filtered_setpoint_k, current_a, load_w, mode]
  plots: true
