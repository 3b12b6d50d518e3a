# Paper Table 2 / Fig. 13: a 45 s heat-load pulse of 330 mW on the cold tip, from the moment it is started.
description: "Table 2 / Fig. 13: 330 mW for 45 s"
type: pulse
amplitude_w: 0.330
width_s: 45.0
start_s: 0.0
