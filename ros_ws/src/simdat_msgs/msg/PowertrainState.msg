# Internal state of the powertrain ECU after computing one tick (perceived by that ECU).

std_msgs/Header header      # stamp = tick start time (simulated)
uint64 tick                 # tick index k
float64 engine_speed_radps  # crankshaft speed [rad/s]
float64 engine_torque_nm    # brake torque at the crankshaft [N m]
float64 wheel_speed_radps   # driven-wheel speed [rad/s]
float64 throttle            # throttle found by inverting the torque map [0..1]
float64 converter_slip      # launch device slip ratio (1 - turbine/impeller speed) [1]
float64 fuel_rate_kgps      # fuel mass flow from the BSFC map [kg/s]
uint8 gear                  # engaged gear; 0 = neutral
uint8 target_gear           # gear chosen by the shift cost function (eq. 2)
bool shift_in_progress      # true while a shift transient is active
bool demand_saturated       # true if the required torque was outside the engine map
