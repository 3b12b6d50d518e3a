# Example pulse train: five 0.2 W pulses of 30 s every 120 s (duty 0.25), the first 10 s after the start.
description: "example: 5 x 0.2 W, 30 s on / 90 s off"
type: pulse_train
amplitude_w: 0.2
period_s: 120.0
width_s: 30.0
count: 5
start_s: 10.0
