# IDS training drive (benign, no attacks): Moderate rain (8 mm/h), speed steps 20 -> 30 -> 10 -> 25 m/s.
# Used by the sim_model.json recipe (simdat_ids/train_cli.py docstring), 40 s per seed.
name: benign_rain
duration_s: 40.0
tick_period_s: 0.02
environment:
  backend: kinematic
  lanes: 3
  ego_lane: 1
ego:
  initial_speed_mps: 20.0
  speed_profile:
    - {t_s: 0.0, speed_mps: 20.0}
    - {t_s: 8.0, speed_mps: 30.0}
    - {t_s: 18.0, speed_mps: 10.0}
    - {t_s: 28.0, speed_mps: 25.0}
  max_accel_mps2: 2.0
  max_decel_mps2: 3.0
  follow_time_gap_s: 1.5
lead:
  present: true
  initial_gap_m: 40.0
  initial_speed_mps: 20.0
weather:
  rain_mm_h: 8.0
  fog_visibility_m: .inf
events: []
attacks: []
ids: {}
