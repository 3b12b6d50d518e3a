# Parameters of the TC/TM gateway node (cryocooler_ros.tctm.params declares them: type, unit, range).
# Top-level names are the valued telecommands' initial values (same names, units and ranges as
# config/tctm_dictionary.yaml); a TC of that name changes them at run time.
tctm_gateway:
  ros__parameters:
    setpoint_k: 140.0  # Initial imaging set-point (TC setpoint_k) [K]
    standby_setpoint_k: 150.0  # Initial power-saving standby set-point (TC standby_setpoint_k) [K]
    controller: "2dof"  # Initial PI structure (TC controller)
    kp: 10.0  # Initial proportional gain (TC kp)
    ki: 0.3  # Initial integral gain (TC ki)
    filter_a: 0.98  # Initial 2-DOF set-point filter coefficient, < 1 (TC filter_a)
    open_loop_current_a: 1.55  # Initial OPEN_LOOP drive current (TC open_loop_current_a) [A]
    base_load_w: 0.0  # Initial base heat load for the load injector (TC base_load_w) [W]
    cold_tip_high_limit_k: 180.0  # Cold tip too warm in closed loop (TC cold_tip_high_limit_k) [K]
    cold_tip_low_limit_k: 125.0  # Cold tip over-cooled while driven (TC cold_tip_low_limit_k) [K]
    stability_band_k: 0.1  # Stability band half-width in IMAGING (TC stability_band_k) [K]
    saturation_limit_s: 120.0  # Longest saturated current command in closed loop (TC saturation_limit_s) [s]
    stall_min_drop_k: 1.0  # Least cold-tip drop per stall window in COOLDOWN (TC stall_min_drop_k) [K]
    tm:
      rate_hz: 1.0  # Housekeeping packet rate [Hz]
    initial_mode: "OFF"  # Mode at start-up
    cooldown:
      current_a: 2.0  # Open-loop drive during COOLDOWN (fast approach) [A]
      handover_band_k: 1.0  # COOLDOWN hands over to IMAGING when the cold tip is at most this far above the imaging set-point [K]
      handover_persistence: 3  # Consecutive valid samples inside the hand-over band needed [samples]
    safe:
      current_a: 1.0  # Reduced open-loop drive in SAFE [A]
      exit_mode: "OFF"  # Mode clear_safe goes to
    limits:
      max_stroke_m: 0.0018  # Over-stroke limit: a TC open_loop_current_a whose stroke at the present operating point would exceed this is refused (= plant drive.max_stroke_m) [m]
    sensor:
      min_k: 1.4  # Lowest plausible cold-tip reading (DT-670 range) [K]
      max_k: 500.0  # Highest plausible cold-tip reading (DT-670 range) [K]
      stale_s: 3.0  # A temperature sample older than this is stale [s]
    health:
      recovery_persistence: 3  # Consecutive good evaluations before a tripped check is reported recovered [evaluations]
      saturation:
        high_a: 2.0  # Current command at or above this is saturated (used when the controller does not report saturation) [A]
        low_a: 0.0  # Current command at or below this is saturated (idem) [A]
        persistence: 1  # Consecutive violations of check saturation before it trips [samples]
        action: "event"  # What check saturation does when it trips
      stall:
        window_s: 120.0  # Length of one stall-check window in COOLDOWN [s]
        persistence: 2  # Consecutive violations of check stall before it trips [windows]
        action: "event"  # What check stall does when it trips
      cold_tip_high:
        persistence: 5  # Consecutive violations of check cold_tip_high before it trips [samples]
        action: "event"  # What check cold_tip_high does when it trips
      cold_tip_low:
        persistence: 5  # Consecutive violations of check cold_tip_low before it trips [samples]
        action: "safe"  # What check cold_tip_low does when it trips
      stability:
        persistence: 10  # Consecutive violations of check stability before it trips [samples]
        action: "event"  # What check stability does when it trips
      sensor:
        persistence: 3  # Consecutive violations of check sensor before it trips [evaluations]
        action: "safe"  # What check sensor does when it trips
      frozen:
        enabled: true  # Frozen-reading check on (reading inside the stability band repeats exactly): the readout has noise (20 uV rms at 16 bit), so a live reading never repeats exactly for long; set false for a noise-free plant (sensor.noise_enabled false)
        persistence: 30  # Consecutive repeats of the previous valid reading before check frozen trips (18 s at 0.6 s) [repeated samples]
        action: "safe"  # What check frozen does when it trips
      drift:
        # Steady-state load line of the calibrated plant (config/plant.yaml; model.steady_state.current_for_cold_tip)
        load_line_k: [135.0, 137.5, 140.0, 142.5, 145.0, 147.5, 150.0, 152.5, 155.0, 157.5, 160.0]  # Load-line temperatures (increasing) [K]
        load_line_a: [2.1381, 1.9393, 1.8168, 1.7307, 1.6661, 1.6157, 1.5753, 1.5424, 1.5151, 1.4922, 1.4728]  # Drive current that holds each temperature without load [A]
        load_line_a_per_w: [1.744, 1.295, 1.123, 1.028, 0.966, 0.924, 0.892, 0.869, 0.851, 0.837, 0.826]  # Extra drive current per watt of heat load [A/W]
        window_s: 24.0  # Averaging window of the drive current's load-line residual [s]
        tolerance_a: 0.01  # Largest plausible mean difference between drive current and load-line current [A]
        settle_s: 120.0  # Wait after a mode change or a change of the heat load (plant not at equilibrium) [s]
        max_setpoint_rate_k_per_s: 0.002  # Wait while the filtered set-point moves faster than this [K/s]
        persistence: 3  # Consecutive violations of check drift before it trips [controller samples]
        action: "event"  # What check drift does when it trips
