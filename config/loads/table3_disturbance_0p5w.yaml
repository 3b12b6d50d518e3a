# Paper Table 3 / Figs 14-16: the 0.5 W load disturbance. The paper gives no duration; we use 60 s, long enough
# for the disturbance response to peak (17-19 s) and settle (27-33 s) before the trailing edge, so the leading-edge
# metrics are those of a step. The trailing edge gives a mirror-image response after 60 s.
description: "Table 3: 0.5 W disturbance for 60 s (duration chosen, not in the paper)"
type: pulse
amplitude_w: 0.5
width_s: 60.0
start_s: 0.0
