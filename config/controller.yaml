# Temperature controller (node `controller`), cryocooler_ros.control. Declared in cryocooler_ros/control/params.py.
# Gains are the paper's Table 3 values, verbatim; see docs/controller.md for the scaling and sample period.
controller:
  ros__parameters:
    sample_period_s: 1.2          # s; a = 0.98 -> filter time constant 49.5 Ts = 59.4 s (2-DOF settling ~240 s)
    structure: 2dof               # 1dof | 2dof
    gains:
      kp: 10.0                    # drive units per K (paper: 7.5 / 15 for 1-DOF, 10 for 2-DOF)
      ki: 0.3                     # drive units per K s (Ki = Kp / tau_i)
    setpoint_filter:
      a: 0.98                     # eq 13, per sample
    drive:
      gain_a_per_unit: 0.075      # A per drive unit (75 mA of coil-current amplitude); docs/controller.md
      current_min_a: 0.0          # A
      current_max_a: 2.2          # A, drive limit (holding 141 K needs about 1.78 A)
    antiwindup:
      strategy: conditional       # none | back_calculation | conditional (docs/controller.md: why not back-calc.)
      tracking_time_s: 10.0       # s, back-calculation tracking time constant
    sensor:
      min_k: 1.4                  # K, samples outside [min_k, max_k] are invalid
      max_k: 500.0                # K
    setpoint:
      min_k: 40.0                 # K
      max_k: 300.0                # K
    stale:
      periods: 3                  # sample periods without a valid sample -> stale
      action: hold                # hold | reduce
      reduced_current_a: 0.0      # A, with action reduce
    startup:
      mode: "off"                 # off | open_loop | closed_loop
      current_a: 0.0              # A
      setpoint_k: 151.0           # K
