# A RAV4 drive with a long overrun for tests/test_ids_rav4.py: launch and 97 km/h cruise, then
# a slow-down the driver makes off the accelerator (0.6 m/s^2 at most, more than road load and
# engine drag give at that speed), so the car coasts from 97 to 45 km/h for about 23 s
# (41-64 s). The preset releases lock-up off the pedal (torque_converter.
# lockup_release_off_pedal, [TOY-ECT]): the engine runs below the gear line on the open
# converter all the way.
name: rav4_coast
duration_s: 70.0
tick_period_s: 0.02
vehicle: rav4_2018_2.5
environment: {backend: kinematic}
ego:
  initial_speed_mps: 0.0
  speed_profile:
    - {t_s: 0.0, speed_mps: 27.0}
    - {t_s: 40.0, speed_mps: 12.0}
  max_accel_mps2: 2.0
  max_decel_mps2: 0.6
  speed_gain_per_s: 0.5
  follow_time_gap_s: 0.0
lead: {present: false}
