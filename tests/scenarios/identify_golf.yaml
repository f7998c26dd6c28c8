# Known-truth drive for `simdat identify` (tests/test_identify_sim.py): the default Golf
# preset, kinematic backend, no lead, speed held in steps from 4 to 36 m/s so that the gearbox
# settles in every gear for a few seconds, then a coast down.
name: identify_golf_steps
duration_s: 80.0
tick_period_s: 0.02
environment: {backend: kinematic}
ego:
  initial_speed_mps: 0.0
  speed_profile:
    - {t_s: 0.0, speed_mps: 4.0}
    - {t_s: 8.0, speed_mps: 7.0}
    - {t_s: 16.0, speed_mps: 10.0}
    - {t_s: 24.0, speed_mps: 14.0}
    - {t_s: 32.0, speed_mps: 19.0}
    - {t_s: 41.0, speed_mps: 25.0}
    - {t_s: 51.0, speed_mps: 31.0}
    - {t_s: 62.0, speed_mps: 36.0}
    - {t_s: 72.0, speed_mps: 10.0}
  max_accel_mps2: 1.5
  max_decel_mps2: 2.0
  speed_gain_per_s: 0.5
  follow_time_gap_s: 0.0
lead: {present: false}
