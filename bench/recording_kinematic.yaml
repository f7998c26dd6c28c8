# The default drive on the fast kinematic backend (bench/recording.py), closing on a slower lead.
name: recording_kinematic
duration_s: 60.0
tick_period_s: 0.02
environment: {backend: kinematic}
ego: {initial_speed_mps: 25.0}
lead: {present: true, initial_gap_m: 40.0, initial_speed_mps: 24.0}
weather: {rain_mm_h: 2.0}
