# Perceived environment of the sensor (radar, LiDAR, AEB) ECU after computing one tick.

std_msgs/Header header          # stamp = tick start time (simulated)
uint64 tick                     # tick index k
RadarTarget[] radar_targets     # radar detections of this tick (may include clutter)
float64 radar_detection_range_m # range at which a reference target is still detected [m]
float64 radar_clutter_db        # clutter power of the Markov clutter process [dB]
uint32 lidar_return_count       # LiDAR returns in this tick [1]
float64 lidar_max_range_m       # LiDAR range under the current extinction [m]
float64 ttc_s                   # time to collision with the in-path target [s]; +inf if none
float64 aeb_decel_request_mps2  # deceleration requested by the AEB function [m/s^2]
