# The SimDAT-AV virtual car, decoded through its DBC (simdat_vehicle/dbc/simdat_vehicle.dbc).
# Drivetrain figures are PLACEHOLDERS (a typical 6-speed compact car) until
# simdat_vehicle/config/vehicle.yaml lands; align gear_ratios, final_drive_ratio and
# tyre_radius_m with it then.
name: simdat
dbc: {package: simdat_vehicle, path: dbc/simdat_vehicle.dbc}
signals:
  - EngineSpeed
  - EngineTorque
  - ThrottlePosition
  - EngineAliveCounter
  - GearActual
  - TransAliveCounter
  - WheelSpeedFL
  - WheelSpeedFR
  - WheelSpeedRL
  - WheelSpeedRR
  - VehicleSpeed
  - VehicleSpeedAliveCounter
  - BrakeLinePressure
  - BrakeAliveCounter
  - AEB_DecelRequest
  - AEB_AliveCounter
  - ObjRange
  - ObjRangeRate
periodicity: {min_frames: 20, aperiodic_jitter_fraction: 0.5}
range: {margin_fraction: 0.1}
burst: {window_s: 0.1, count_margin: 2}
calibration: {quantile: 0.99, scale: 1.0}
kinematic:
  engine:
    engine_speed: EngineSpeed
    gear: GearActual
    wheel_speeds: [WheelSpeedFL, WheelSpeedFR]   # driven (front) axle
    gear_ratios: {1: 3.58, 2: 2.02, 3: 1.35, 4: 1.03, 5: 0.84, 6: 0.69}   # placeholder
    final_drive_ratio: 3.94   # placeholder
    tyre_radius_m: 0.316      # placeholder (205/55 R16)
    min_speed_mps: 2.0        # below this the torque converter decouples engine and wheels
    max_age_s: 0.05
  consistency_groups:
    - {name: wheel_speeds, signals: [WheelSpeedFL, WheelSpeedFR, WheelSpeedRL, WheelSpeedRR,
                                     VehicleSpeed], max_age_s: 0.05}
  rate_limits:
    # Hydraulic build-up: ~20 MPa in ~0.15 s at most (placeholder actuation limit).
    - {signal: BrakeLinePressure, max_rate_per_s: 1.5e8}
