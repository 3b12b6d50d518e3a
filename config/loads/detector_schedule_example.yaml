# Example detector-mode schedule (powers added to the base load): IMAGING 0.5 W for 10 min, IDLE 0.05 W for
# 5 min, READOUT 0.2 W for 2 min, then IDLE for ever.
description: "example: IMAGING 0.5 W 10 min, IDLE 0.05 W 5 min, READOUT 0.2 W 2 min, IDLE"
type: schedule
steps:
  - {at_s: 0.0, mode: IMAGING, power_w: 0.5}
  - {at_s: 600.0, mode: IDLE, power_w: 0.05}
  - {at_s: 900.0, mode: READOUT, power_w: 0.2}
  - {at_s: 1020.0, mode: IDLE, power_w: 0.05}
