# One radar detection as perceived by the sensor ECU.

float64 range_m             # radial range [m]
float64 range_rate_mps      # radial velocity, negative when closing [m/s]
float64 azimuth_rad         # azimuth, positive to the left [rad]
float64 snr_db              # signal-to-noise ratio of the detection [dB]
