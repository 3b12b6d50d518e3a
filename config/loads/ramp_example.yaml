# Example ramp: the detector load rises linearly from 0 to 0.3 W over 5 min, then holds 0.3 W.
description: "example: 0 -> 0.3 W over 300 s, then hold"
type: ramp
from_w: 0.0
to_w: 0.3
duration_s: 300.0
start_s: 0.0
