# Internal state of the hydraulic brake ECU after computing one tick.

std_msgs/Header header      # stamp = tick start time (simulated)
uint64 tick                 # tick index k
float64 decel_request_mps2  # deceleration requested on the CAN bus [m/s^2]
float64 line_pressure_pa    # wheel-cylinder line pressure [Pa]
float64 brake_torque_nm     # total brake torque over all wheels [N m]
float64 decel_mps2          # deceleration produced by the brakes [m/s^2]
uint32 rejected_requests    # brake requests rejected so far (E2E or SecOC failure) [1]
