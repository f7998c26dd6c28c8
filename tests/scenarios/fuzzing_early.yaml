# Test copy of simdat_ids/config/scenarios/fuzzing.yaml with the attack moved to tick 40.
# Fuzzing: 4 frames per tick with random ids and payloads.
# 20 s on the kinematic backend (highway traffic is irrelevant to the bus): 90 km/h in light
# rain behind a lead vehicle; the attack runs from t = 10 s (tick 500) for 5 s.
# Run with the attacker client: --clients attacker,brake,bus,ids,powertrain,sensor
name: attack_fuzzing
duration_s: 20.0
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
  initial_gap_m: 40.0
  initial_speed_mps: 25.0
weather:
  rain_mm_h: 2.0            # light rain (AMS: < 2.5 mm/h)
  fog_visibility_m: .inf
events: []
attacks:
  - {type: fuzzing, start_tick: 40, duration_ticks: 40, frames_per_tick: 4}
ids: {}
