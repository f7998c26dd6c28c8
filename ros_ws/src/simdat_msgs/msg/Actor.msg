# Ground-truth state of one road user of the scenario backend (never seen by an ECU directly).

uint32 id                   # stable actor id; 0 is the ego vehicle
float64 x_m                 # longitudinal position along the road [m]
float64 y_m                 # lateral position [m]
float64 speed_mps           # longitudinal speed [m/s]
float64 heading_rad         # heading relative to the road [rad]
float64 length_m            # vehicle length [m]
int32 lane_index            # lane index, 0 = rightmost
