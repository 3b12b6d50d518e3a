# A constant extra detector load of 50 mW (detector IDLE), on top of the base load.
description: "constant 50 mW (detector idle)"
type: constant
power_w: 0.05
