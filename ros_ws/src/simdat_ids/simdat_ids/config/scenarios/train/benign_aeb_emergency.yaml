# IDS training drive (benign, no attacks): rain (15 mm/h), lead brakes at 9 m/s^2 at t = 15 s
# from a 30 m gap: AEB emergency braking to standstill (ABS slip, open clutch).
# Used by the sim_model.json recipe (simdat_ids/train_cli.py docstring), 40 s per seed.
name: benign_aeb_emergency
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
  max_accel_mps2: 2.0
  max_decel_mps2: 3.0
  follow_time_gap_s: 1.5
lead:
  present: true
  initial_gap_m: 30.0
  initial_speed_mps: 25.0
weather:
  rain_mm_h: 15.0
  fog_visibility_m: .inf
events: 
  - {type: lead_brake, t_s: 15.0, decel_mps2: 9.0}
attacks: []
ids: {}
