# IDS training drive (benign, no attacks): Dry road, speed steps 25 -> 14 -> 31 -> 20 m/s (shifts through the gears).
# Used by the sim_model.json recipe (simdat_ids/train_cli.py docstring), 40 s per seed.
name: benign_dry_cruise
duration_s: 40.0
tick_period_s: 0.02
environment:
  backend: kinematic
  lanes: 3
  ego_lane: 1
ego:
  initial_speed_mps: 25.0
  speed_profile:
    - {t_s: 0.0, speed_mps: 25.0}
    - {t_s: 8.0, speed_mps: 14.0}
    - {t_s: 18.0, speed_mps: 31.0}
    - {t_s: 30.0, speed_mps: 20.0}
  max_accel_mps2: 2.0
  max_decel_mps2: 3.0
  follow_time_gap_s: 1.5
lead:
  present: true
  initial_gap_m: 40.0
  initial_speed_mps: 25.0
weather:
  rain_mm_h: 0.0
  fog_visibility_m: .inf
events: []
attacks: []
ids: {}
