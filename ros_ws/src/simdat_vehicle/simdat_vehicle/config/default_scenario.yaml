# Default scenario: one minute of highway driving at ~90 km/h in light rain behind a lead
# vehicle that brakes hard at t = 30 s (AEB-relevant), with light background traffic.
name: default_highway_lead_brake
duration_s: 60.0
tick_period_s: 0.02
environment:
  backend: highway          # highway | kinematic
  lanes: 3
  ego_lane: 1
  vehicles_count: 8         # background traffic besides ego and lead
  vehicles_density: 1.0
  road_length_m: 10000.0
  road_grade_rad: 0.0
ego:
  initial_speed_mps: 25.0
  speed_profile:
    - {t_s: 0.0, speed_mps: 25.0}
  max_accel_mps2: 2.0
  max_decel_mps2: 3.0
  follow_time_gap_s: 1.5    # ACC-like gap keeping; cannot stop for a 6 m/s^2 lead alone
lead:
  present: true
  initial_gap_m: 40.0
  initial_speed_mps: 25.0
weather:
  rain_mm_h: 2.0            # light rain (AMS: < 2.5 mm/h)
  fog_visibility_m: .inf    # no fog
events:
  - {type: lead_brake, t_s: 30.0, decel_mps2: 6.0}
attacks: []
ids: {}
