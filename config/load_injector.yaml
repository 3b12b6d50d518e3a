# Load injector (node `load_injector`): the detector heat load Q_ab the plant adds at the cold tip (W).
# Declared in cryocooler_ros/load/params.py (LOAD_PARAMS); profiles are config/loads/<name>.yaml.
load_injector:
  ros__parameters:
    load:
      base_load_w: 0.0        # W, always added; the schedules model detector modes on top of it
      max_load_w: 2.0         # W, total (base + profile) above this is refused
      max_width_s: 3600.0     # s, longest pulse accepted
    publish:
      period_s: 0.1           # s, load topic period on the node's clock
      state_period_s: 1.0     # s, state (telemetry) topic period
    profiles:
      directory: loads        # config/loads/*.yaml, one named profile per file
      default: ""             # profile started at node start-up ("" = base load only)
