# THE telecommand / telemetry / event dictionary of the cryocooler electronics (F Prime style: one place).
#
# The gateway core (cryocooler_ros.tctm), the CLI (`cryocooler tc --list`), the verification of every TC, the
# README's TC/TM table and docs/tctm.md are all generated from this file. Adding a telecommand is one entry here
# (plus, for a valued TC, its initial value: a gateway parameter of the same name in cryocooler_ros/tctm/params.py).
#
# Telecommand keys: name, type (float | enum | none), unit, min, max, min_exclusive, max_exclusive, choices,
#   modes (modes in which the TC is allowed), target (gateway | controller | load_injector), parameter (the
#   parameter of the target it sets, null for gateway actions), description.
#   float needs unit/min/max; enum needs choices; none takes no argument and has none of them.
# Telemetry keys: name, type (float | int | bool | str), unit, description, and optional static limits
#   warn_low, warn_high, error_low, error_high (a value strictly beyond a limit is WARN / ERROR).
#   Actionable, TC-settable limits live in the health checks (docs/tctm.md), not here.
# Event keys: name, severity (DEBUG | INFO | WARNING | ERROR), format (str.format with named fields, units written).
#
# Quote OFF/ON/YES/NO: YAML reads them unquoted as booleans.

version: 1

modes: &all_modes ["OFF", COOLDOWN, STANDBY, IMAGING, OPEN_LOOP, SAFE]

telecommands:
  # ---- gateway actions ----------------------------------------------------------------------------------------
  - name: mode
    type: enum
    choices: ["OFF", COOLDOWN, STANDBY, IMAGING, OPEN_LOOP]
    modes: ["OFF", COOLDOWN, STANDBY, IMAGING, OPEN_LOOP]
    target: gateway
    parameter: null
    description: Operating mode; the transition table of docs/tctm.md applies. SAFE is left only by clear_safe.
  - name: noop
    type: none
    modes: *all_modes
    target: gateway
    parameter: null
    description: No operation; verifies the TC path (sequence and accepted counter advance).
  - name: reset_counters
    type: none
    modes: *all_modes
    target: gateway
    parameter: null
    description: Reset the accepted and rejected TC counters to 0 (the TC sequence number keeps counting).
  - name: clear_safe
    type: none
    modes: [SAFE]
    target: gateway
    parameter: null
    description: Leave SAFE to the configured exit mode (safe.exit_mode) and re-arm the health checks.
  - name: enter_safe
    type: none
    modes: ["OFF", COOLDOWN, STANDBY, IMAGING, OPEN_LOOP]
    target: gateway
    parameter: null
    description: Enter SAFE by command (reduced drive safe.current_a), as the health monitor would.
  # ---- controller ---------------------------------------------------------------------------------------------
  - name: setpoint_k
    type: float
    unit: K
    min: 120.0
    max: 200.0
    modes: *all_modes
    target: controller
    parameter: setpoint_k
    description: Imaging set-point (used in COOLDOWN and IMAGING); must lie inside the cold-tip health limits.
  - name: standby_setpoint_k
    type: float
    unit: K
    min: 120.0
    max: 200.0
    modes: *all_modes
    target: controller
    parameter: setpoint_k
    description: Power-saving set-point used in STANDBY; must lie inside the cold-tip health limits.
  - name: controller
    type: enum
    choices: [1dof, 2dof]
    modes: *all_modes
    target: controller
    parameter: structure
    description: PI structure, 1-DOF or 2-DOF with the set-point filter (switched bumplessly by the controller).
  - name: kp
    type: float
    unit: "1"
    min: 0.0
    max: 100.0
    modes: *all_modes
    target: controller
    parameter: gains.kp
    description: Proportional gain of the PI (paper 7.5 / 15 / 10).
  - name: ki
    type: float
    unit: "1"
    min: 0.0
    max: 10.0
    modes: *all_modes
    target: controller
    parameter: gains.ki
    description: Integral gain of the PI, Ki = Kp/tau_i (paper 0.3).
  - name: filter_a
    type: float
    unit: "1"
    min: 0.0
    max: 1.0
    max_exclusive: true
    modes: *all_modes
    target: controller
    parameter: setpoint_filter.a
    description: 2-DOF set-point filter coefficient a of y[n] = a*y[n-1] + (1-a)*x[n] (paper 0.98).
  - name: open_loop_current_a
    type: float
    unit: A
    min: 0.0
    max: 2.2  # = controller drive.current_max_a (config/controller.yaml): an accepted TC always takes effect
    modes: *all_modes
    target: controller
    parameter: current_a
    description: Drive current in OPEN_LOOP (paper 1.55 A gives 151 K); refused if its piston stroke at the present operating point would exceed limits.max_stroke_m.
  # ---- load injector ------------------------------------------------------------------------------------------
  - name: base_load_w
    type: float
    unit: W
    min: 0.0
    max: 2.0
    modes: *all_modes
    target: load_injector
    parameter: base_load_w
    description: Constant detector heat load on the cold tip.
  # ---- health limits ------------------------------------------------------------------------------------------
  - name: cold_tip_high_limit_k
    type: float
    unit: K
    min: 100.0
    max: 320.0
    modes: *all_modes
    target: gateway
    parameter: cold_tip_high_limit_k
    description: Health limit, cold tip too warm (checked in STANDBY and IMAGING); above every set-point.
  - name: cold_tip_low_limit_k
    type: float
    unit: K
    min: 80.0
    max: 200.0
    modes: *all_modes
    target: gateway
    parameter: cold_tip_low_limit_k
    description: Health limit, cold tip too cold (over-cooling; checked while driven); below every set-point.
  - name: stability_band_k
    type: float
    unit: K
    min: 0.01
    max: 5.0
    modes: *all_modes
    target: gateway
    parameter: stability_band_k
    description: Half-width of the stability band around the set-point (requirement 0.1 K); also time_in_band_s.
  - name: saturation_limit_s
    type: float
    unit: s
    min: 1.0
    max: 3600.0
    modes: *all_modes
    target: gateway
    parameter: saturation_limit_s
    description: Longest time the current command may stay saturated in closed loop.
  - name: stall_min_drop_k
    type: float
    unit: K
    min: 0.01
    max: 100.0
    modes: *all_modes
    target: gateway
    parameter: stall_min_drop_k
    description: Least cold-tip drop per stall window (health.stall.window_s) during COOLDOWN.

telemetry:
  - {name: sequence, type: int, unit: "", description: "Housekeeping packet sequence number (1, 2, ... without gaps)."}
  - {name: time_s, type: float, unit: s, description: "Time of the packet on the graph's clock."}
  - {name: mode, type: str, unit: "", description: "Operating mode (OFF COOLDOWN STANDBY IMAGING OPEN_LOOP SAFE)."}
  - {name: safe, type: bool, unit: "", description: "True while in SAFE."}
  - {name: safe_cause, type: str, unit: "", description: "What put the gateway in SAFE (check name or enter_safe)."}
  - {name: controller_mode, type: str, unit: "", description: "What the controller is told (off open_loop closed_loop)."}
  - name: cold_tip_k
    type: float
    unit: K
    error_low: 1.4
    error_high: 500.0
    description: Last valid cold-tip temperature (sensor calibration range 1.4-500 K); null before the first.
  - {name: setpoint_k, type: float, unit: K, description: "Active commanded set-point (imaging or standby by mode)."}
  - {name: imaging_setpoint_k, type: float, unit: K, description: "Imaging set-point (TC setpoint_k)."}
  - {name: standby_setpoint_k, type: float, unit: K, description: "Standby set-point (TC standby_setpoint_k)."}
  - {name: filtered_setpoint_k, type: float, unit: K, description: "Set-point after the 2-DOF filter, from the controller."}
  - name: current_a
    type: float
    unit: A
    warn_high: 2.4
    error_high: 2.5
    description: Motor current command, from the controller.
  - {name: power_w, type: float, unit: W, description: "Electrical input power of the drive."}
  - {name: stroke_m, type: float, unit: m, description: "Piston stroke amplitude."}
  - {name: load_w, type: float, unit: W, description: "Heat load on the cold tip, from the load injector / plant."}
  - {name: base_load_w, type: float, unit: W, description: "Commanded base heat load (TC base_load_w)."}
  - {name: controller, type: str, unit: "", description: "PI structure (1dof or 2dof)."}
  - {name: kp, type: float, unit: "1", description: "Proportional gain."}
  - {name: ki, type: float, unit: "1", description: "Integral gain."}
  - {name: filter_a, type: float, unit: "1", description: "Set-point filter coefficient a."}
  - {name: open_loop_current_a, type: float, unit: A, description: "Current the controller drives in open loop now."}
  - {name: tc_accepted, type: int, unit: "", description: "Accepted TCs since start or reset_counters."}
  - {name: tc_rejected, type: int, unit: "", description: "Rejected TCs since start or reset_counters."}
  - {name: tc_sequence, type: int, unit: "", description: "Sequence number of the last TC (0 before the first)."}
  - {name: last_tc, type: str, unit: "", description: "Name of the last TC (\"\" before the first)."}
  - {name: last_tc_accepted, type: bool, unit: "", description: "Whether the last TC was accepted (null before)."}
  - {name: health, type: str, unit: "", description: "Health summary OK WARN ERROR STALE."}
  - {name: tripped_checks, type: str, unit: "", description: "Comma-separated health checks now tripped."}
  - {name: time_in_band_s, type: float, unit: s, description: "Time the cold tip has stayed within the band of setpoint_k in closed loop."}
  - {name: sensor_valid, type: bool, unit: "", description: "Whether the last temperature sample was valid."}
  - {name: sample_age_s, type: float, unit: s, description: "Age of the last valid temperature sample (null before)."}
  - {name: samples, type: int, unit: "", description: "Telemetry samples received."}
  - {name: tm_invalid, type: int, unit: "", description: "Telemetry samples with an invalid (non-finite, absurd) value."}
  - {name: cold_tip_high_limit_k, type: float, unit: K, description: "Health limit (TC cold_tip_high_limit_k)."}
  - {name: cold_tip_low_limit_k, type: float, unit: K, description: "Health limit (TC cold_tip_low_limit_k)."}
  - {name: stability_band_k, type: float, unit: K, description: "Stability band half-width (TC stability_band_k)."}
  - {name: saturation_limit_s, type: float, unit: s, description: "Saturation time limit (TC saturation_limit_s)."}
  - {name: stall_min_drop_k, type: float, unit: K, description: "Stall threshold per window (TC stall_min_drop_k)."}

events:
  - {name: TC_ACCEPTED, severity: INFO, format: "TC #{sequence} {command}{value}{unit} accepted"}
  - {name: TC_REJECTED, severity: WARNING, format: "TC #{sequence} {command} rejected ({code}): {reason}"}
  - {name: MODE_CHANGED, severity: INFO, format: "mode {old} -> {new} ({cause})"}
  - name: COOLDOWN_HANDOVER
    severity: INFO
    format: "cool-down hand-over to IMAGING at {cold_tip_k:.3f} K (set-point {setpoint_k:.3f} K, band {band_k:.3f} K)"
  - {name: LIMIT_VIOLATED, severity: WARNING, format: "health check {check} tripped after {count} violations: {detail}"}
  - {name: LIMIT_RECOVERED, severity: INFO, format: "health check {check} recovered: {detail}"}
  - {name: SAFE_ENTERED, severity: ERROR, format: "SAFE entered from {old} by {cause}; drive reduced to {current_a:.3f} A"}
  - {name: SAFE_LEFT, severity: INFO, format: "SAFE left by clear_safe -> {new}"}
  - {name: FORWARD_CONFIRMED, severity: INFO, format: "{node} took {parameters}"}
  - {name: FORWARD_FAILED, severity: WARNING, format: "{node} refused the forwarded TC(s): {reason}"}
  - {name: COUNTERS_RESET, severity: INFO, format: "TC counters reset (were {accepted} accepted, {rejected} rejected)"}
