# The README demo (`simdat run` without --scenario): 30 s of the default highway drive
# (highway-env traffic, light rain, the lead vehicle brakes at t = 20 s and AEB reacts) with
# an RPM masquerade from t = 8 s for 4 s: the powertrain ECU is silenced and the attacker
# sends ENGINE_DATA/TRANSMISSION on schedule with continued counters and valid CRCs at
# 6500 rpm, protocol-correct but impossible at 90 km/h in the reported gear.
name: demo_highway_rpm_spoof
duration_s: 30.0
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
  - {type: lead_brake, t_s: 20.0, decel_mps2: 6.0}
attacks:
  - {type: rpm_spoof, start_tick: 400, duration_ticks: 200, rpm: 6500.0}
ids: {}
