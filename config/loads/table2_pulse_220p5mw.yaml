# Paper Table 2 / Fig. 12: a 45 s heat-load pulse of 220.5 mW on the cold tip, from the moment it is started.
description: "Table 2 / Fig. 12: 220.5 mW for 45 s"
type: pulse
amplitude_w: 0.2205
width_s: 45.0
start_s: 0.0
