# Paper Table 2 / Fig. 11: a 45 s heat-load pulse of 118.8 mW on the cold tip, from the moment it is started.
description: "Table 2 / Fig. 11: 118.8 mW for 45 s"
type: pulse
amplitude_w: 0.1188
width_s: 45.0
start_s: 0.0
