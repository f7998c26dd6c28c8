# Ground-truth world snapshot of one tick, produced by the supervisor's scenario backend.

std_msgs/Header header      # stamp = tick start time (simulated); frame_id = "map"
uint64 tick                 # tick index k; the snapshot is valid at k * tick period
float64 ego_x_m             # ego longitudinal position [m]
float64 ego_speed_mps       # ego speed over ground [m/s]
float64 ego_accel_mps2      # ego longitudinal acceleration [m/s^2]
float64 road_grade_rad      # road grade, positive uphill [rad]
bool lead_present           # true if a lead vehicle is in the ego lane
float64 lead_range_m        # bumper-to-bumper range to the lead vehicle [m]; NaN if none
float64 lead_range_rate_mps # range rate, negative when closing [m/s]; NaN if none
float64 rain_mm_h           # rain rate [mm/h]
float64 fog_visibility_m    # meteorological visibility [m]; +inf for clear air
Actor[] actors              # every actor of the scenario, ego first
