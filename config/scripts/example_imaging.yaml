# Example TC script: cool down, image at 140 K, step the set-point, idle in STANDBY.
# Run it with `cryocooler tc --script config/scripts/example_imaging.yaml` (format: docs/tctm.md).
name: example_imaging
description: Cool-down, hand-over to IMAGING, a set-point step and a power-saving STANDBY.
on_reject: stop
steps:
  - {tc: noop, comment: check the TC path}
  - {tc: controller, value: 2dof}
  - {tc: setpoint_k, value: 140.0}
  - {tc: mode, value: COOLDOWN, at_s: 5}
  - wait:
      until: "mode == 'IMAGING'"          # the automatic hand-over near the set-point
      timeout_s: 3600
  - {tc: mode, value: IMAGING, comment: already there after the hand-over; accepted and changes nothing}
  - wait:
      until: "abs(cold_tip_k - setpoint_k) < 0.1"
      for_s: 60
      timeout_s: 1800
  - {tc: setpoint_k, value: 141.0, after_s: 30}
  - wait:
      until: "abs(cold_tip_k - setpoint_k) < 0.1"
      for_s: 60
      timeout_s: 1800
  - {tc: kp, value: 12.0, on_reject: continue}
  - {tc: mode, value: STANDBY, after_s: 120}
  - wait:
      until: "abs(cold_tip_k - setpoint_k) < 0.1"
      for_s: 60
      timeout_s: 3600
  - {tc: noop}
