# IDS training drive (benign, no attacks): The default highway drive (background traffic) with its lead braking at 25 s.
# Used by the sim_model.json recipe (simdat_ids/train_cli.py docstring), 40 s per seed.
name: benign_highway
duration_s: 40.0
tick_period_s: 0.02
environment:
  backend: highway
  lanes: 3
  ego_lane: 1
  vehicles_count: 8
  vehicles_density: 1.0
ego:
  initial_speed_mps: 25.0
  speed_profile:
    - {t_s: 0.0, speed_mps: 25.0}
  max_accel_mps2: 2.0
  max_decel_mps2: 3.0
  follow_time_gap_s: 1.5
lead:
  present: true
  initial_gap_m: 40.0
  initial_speed_mps: 25.0
weather:
  rain_mm_h: 2.0
  fog_visibility_m: .inf
events: 
  - {type: lead_brake, t_s: 25.0, decel_mps2: 6.0}
attacks: []
ids: {}
