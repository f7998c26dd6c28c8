# Toyota RAV4 2018 (XA40 facelift, 2.5 L 2AR-FE, U760E 6-speed automatic with torque converter,
# FWD; the AWD version drives the front axle too). Bus: opendbc's toyota_new_mc_pt DBC
# (opendbc 0.3.1, MIT, vendored with its IMPORTs resolved in simdat_vehicle/dbc/ with
# LICENSE.opendbc). Built from the DBC and published figures only; nothing here was fitted or
# chosen on any drive. Tags:
# [DBC]    toyota_new_mc_pt.dbc (message and signal layouts, scales, the VAL_ tables).
# [TMC-AT] Toyota service information, U760E automatic transaxle: ratios 3.300 / 1.900 /
#          1.420 / 1.000 / 0.713 / 0.608, differential 4.356 incl. counter gear
#          (zatonevkredit.ru/repair_manuals/raw_content/AWJFi4W9BFyj9RK37q9R; the page names
#          the U760E, not the vehicle: the final drive is the one figure not tied to the RAV4).
# [TMC-SD] Toyota U760E service data (zatonevkredit.ru/repair_manuals/raw_content/
#          AWFkGLCM48W0qXwJHhdu): engine stall speed in D 2330..2930 rpm, idle in N
#          610..710 rpm (A/C off), N->D time lag < 1.2 s.
# [TMC-EN] Toyota 2AR-FE engine specification (zatonevkredit.ru/repair_manuals/raw_content/
#          AWJF21_RU9h2CeTmeP8J): 133 kW at 6000 rpm, 231 Nm at 4100 rpm.
# [LTN]    Toyota's XA40 specification table in L. Weitzman, "Road beat: Toyota's RAV4 is all
#          grown up", Lake Tahoe News, Feb 2015: tyres P225/65R17 (LE, XLE), P235/55R18 (Ltd);
#          wheelbase 104.7 in, track (f/r) 61.4/61.4 in, turning circle 36.7 ft.
# [TM]     US Army TM 9-8000 "Principles of Automotive Vehicles", fig. 21-19 text: lock-up
#          "usually designed to operate in high gear at speeds over 35 mph (56 km/h)".
# [OP]     openpilot's Toyota CarState message rates: ENGINE_RPM 42 Hz, WHEEL_SPEEDS 80 Hz,
#          GEAR_PACKET 1 Hz.
# [TOY-ECT] Toyota ECT training text "Control of Lock-up" / "Control of Flex Lock-up" (Engine
#          & ECT ECU), reproduced at youronlinemechanic.com/control-of-lock-up/ and
#          toyotaguru.us/engine-control-systems/control-of-lockup.html: lock-up cancelled on
#          the stop light switch, the throttle's IDL contacts closing, low coolant temperature,
#          and during up- and downshifts.
# [est]    an engineering estimate where no figure is published, stated as such.
#
# What is fitted, and on what: only the IDS model (tolerances, periods, byte ranges) by
# `simdat ids train` / `simdat ids eval --train-until`, on the benign part of each drive; the
# profile records the physics those fits start from.
name: toyota_rav4_2018
dbc: {package: simdat_vehicle, path: dbc/toyota_new_mc_pt.dbc}
signals:
  - ENGINE_RPM.RPM                      # [DBC] 0.78125 rpm/bit
  - WHEEL_SPEEDS.WHEEL_SPEED_FL         # [DBC] 0.01 km/h/bit, offset -67.67 km/h
  - WHEEL_SPEEDS.WHEEL_SPEED_FR
  - WHEEL_SPEEDS.WHEEL_SPEED_RL
  - WHEEL_SPEEDS.WHEEL_SPEED_RR
  - SPEED.SPEED                         # [DBC] vehicle speed, 0.01 km/h/bit
  - GEAR_PACKET.GEAR                    # [DBC] selector: 0 D, 1 S, 8 N, 16 R, 32 P (no gear number)
  - GAS_PEDAL.GAS_PEDAL                 # [DBC] accelerator pedal, 0.5 %/bit
  - GAS_PEDAL.ETQREAL                   # [DBC] engine torque (openpilot: "real" torque), 1/32 Nm/bit
  - GAS_PEDAL.GAS_RELEASED              # [DBC] 1: accelerator released
  - BRAKE_MODULE.BRAKE_PRESSED          # [DBC] 1: brake pedal pressed
periodicity: {min_frames: 20, aperiodic_jitter_fraction: 0.5}
range: {margin_fraction: 0.1}
burst: {window_s: 0.1, count_margin: 2}
calibration: {quantile: 0.99, scale: 1.0}
# The new rule set, as road_profile.yaml, with its settings chosen without data there (no
# RAV4 drive was looked at): tolerances from the exponential tail of the benign residuals at
# 1e-6 false alarms per frame and check (the paper's per-frame 99th percentile flags ~1 % of
# benign frames per rule by construction: 2.4 % periodicity FPR on the simulated RAV4 drive's
# second half, trained on its first), and periodicity by each id's clock-offset grid.
fit: {method: tail, false_alarm_per_frame: 1.0e-6, tail_fraction: 0.1,
      periodicity: clock_offset, offset_block_s: 0.5, event_gap_s: 1.0, clock_drift: false}
kinematic:
  engine:
    engine_speed: ENGINE_RPM.RPM
    # No gear signal: GEAR_PACKET.GEAR is the selector, so the gear is tracked as hypotheses.
    wheel_speeds: [WHEEL_SPEEDS.WHEEL_SPEED_FL, WHEEL_SPEEDS.WHEEL_SPEED_FR]  # driven axle
    transmission: automatic
    gear_ratios: {1: 3.300, 2: 1.900, 3: 1.420, 4: 1.000, 5: 0.713, 6: 0.608}  # [TMC-AT]
    final_drive_ratio: 4.356            # [TMC-AT] differential incl. counter gear
    # [LTN] P225/65R17: free radius 17 x 25.4 / 2 + 0.65 x 225 = 362 mm; x 0.97 dynamic
    # (ETRTO rolling circumference rule of thumb) = 0.351 m. P235/55R18: 358 mm free, 1.1 %
    # smaller: covered by relative_tolerance.
    tyre_radius_m: 0.351
    # Tyre size options (1.1 %), tread wear 8 -> 1.6 mm (1.8 %), pressure and load (~1 %)
    # [est]: each gear's line is known to +- 3 %.
    relative_tolerance: 0.03
    min_speed_mps: 2.0                  # [est] below ~7 km/h the converter slips freely (creep)
    max_age_s: 0.1                      # [OP] ENGINE_RPM every 24 ms, WHEEL_SPEEDS every 12.5 ms
    sample_skew_s: 0.04                 # [OP] one RPM period (24 ms) + one wheel period (12.5 ms)
    idle_speed_rpm: 610.0               # [TMC-SD] lower end of 610..710 rpm in N
    max_speed_rpm: 6500.0               # [est] fuel cut-off above rated speed 6000 rpm [TMC-EN]
    # Free engine: 231 Nm [TMC-EN] / 0.15 kg m^2 [est, low end for a 2.5 L I4 with drive
    # plate, so the bound is loose] = 1540 rad/s^2 = 14700 rpm/s.
    max_engine_accel_rpm_per_s: 14700.0
    shift_time_s: 1.0                   # [est] clutch-to-clutch shift incl. inertia phase; N->D < 1.2 s [TMC-SD]
    max_gear_step: 3                    # [est] skip downshifts (kick-down 6 -> 3) are possible
    min_gear_dwell_s: 0.2               # [est] a shift ends with the engine on the new line
    min_tolerance_rpm: 10.0             # [est] crank and ABS sensor noise, a few rpm
    converter:
      lockup_min_speed_mps: 15.6        # [TM] lock-up above 56 km/h; below it the converter may slip
      min_speed_ratio: 0.7              # [est] three-element converter under load in motion
      stall_speed_rpm: 2930.0           # [TMC-SD] upper end of 2330..2930 rpm
      # [TOY-ECT] Toyota's ECT ECU cancels lock-up when the stop light switch comes on and
      # when the throttle's idle contacts close, and re-applies it after a shift; so at any
      # speed, braking or off the accelerator, the converter may slip (the engine below the
      # line on overrun). The hold covers lock-up closing again as a controlled slip
      # (~1 s, [est] as in the simulator's preset) plus a GAS_PEDAL period [OP].
      release:
        - {signal: GAS_PEDAL.GAS_RELEASED, values: [1]}
        - {signal: BRAKE_MODULE.BRAKE_PRESSED, values: [1]}
      release_hold_s: 1.5               # [est]
    neutral:
      signal: GEAR_PACKET.GEAR
      decoupled_values: [8, 16, 32]     # [DBC] N, R (reverse ratio not modelled), P
      max_age_s: 2.5                    # [OP] GEAR_PACKET at 1 Hz
    # A downshift needs a cause (rules/shift_cause.py): the demand rose, or the engine is
    # low in its gear (coasting down). Engine speed leaving its gear's line upwards at a
    # steady demand is no kick-down: that is what tells an RPM ramp from a downshift without
    # a gear number on the bus. Thresholds are fitted on the training frames (the model's
    # kinematic.shift_cause); these are the inputs and priors.
    shift_cause:
      # [DBC] accelerator pedal [%] and engine torque [Nm]; [OP] GAS_PEDAL at 33 Hz. The
      # torque rises before a downshift under cruise control too, where the pedal stays 0.
      demand: [GAS_PEDAL.GAS_PEDAL, GAS_PEDAL.ETQREAL]
      max_age_s: 0.1                    # [OP] GAS_PEDAL every 30 ms: three periods
      # [est] a kick-down follows the pedal within the TCU's shift decision and torque phase;
      # 1.5 s covers a 1 s decision delay plus 40 % of a 0.6..0.8 s clutch-to-clutch shift.
      window_s: 1.5
      # Prior of the coasting limit, raised by training: closed-throttle downshifts of
      # Toyota's A761E, 6 -> 5 at 52..57 km/h (jdmfsm.info rm0000014bs000x), put the engine
      # at <= 1141 rpm in 6th on these ratios [TMC-AT] and tyres [LTN]; rounded up [est].
      coast_downshift_max_rpm: 1200.0
      # The box shifts by itself only in D [DBC VAL_ 956 GEAR 0 "D"]; in S (sequential) the
      # driver may move down at will, so no cause is needed there.
      auto_mode: {signal: GEAR_PACKET.GEAR, values: [0], max_age_s: 2.5}
  # The four wheels part in a turn: each runs at yaw rate x its path radius. At the turning
  # circle (36.7 ft, the outer front wheel) with wheelbase 104.7 in and track 61.4 in [LTN],
  # outer front 5.59 m against inner rear 3.36 m: 2.23 m of radius apart. At the tyres'
  # friction limit (0.9 g, dry asphalt [est]) the yaw rate there is sqrt(0.9 g / 4.3 m, the
  # path radius of the centre of mass) = 1.43 rad/s: 3.2 m/s of spread a benign car can
  # show. A drive that trained on the straight never sees it, so the fitted tolerance never
  # goes below it (a spread check without yaw rate cannot be tighter on roads; on ROAD's
  # dynamometer it can).
  consistency_groups:
    - {name: wheel_speeds, signals: [WHEEL_SPEEDS.WHEEL_SPEED_FL, WHEEL_SPEEDS.WHEEL_SPEED_FR,
                                     WHEEL_SPEEDS.WHEEL_SPEED_RL, WHEEL_SPEEDS.WHEEL_SPEED_RR],
       max_age_s: 0.05, min_tolerance: 3.2}
# Toyota's additive checksum on every message of this DBC that has a CHECKSUM byte [DBC].
# Training arms each check (rules/integrity.py): one that fails on more than 1 % of the
# benign training frames of its message does not hold on that car: disarmed, with a warning.
integrity:
  - {message: SPEED, checksum: toyota}
  - {message: GAS_PEDAL, checksum: toyota}
  - {message: EPS_STATUS, checksum: toyota}
  - {message: STEER_TORQUE_SENSOR, checksum: toyota}
  - {message: PCM_CRUISE, checksum: toyota}
  - {message: PCM_CRUISE_2, checksum: toyota}
provenance:
  figures: 'see the tags above: [DBC], [TMC-AT], [TMC-SD], [TMC-EN], [LTN], [TM], [OP], [est]'
  fitted: 'nothing in this file; tolerances, and which integrity checks run, are fitted by
    simdat ids train / eval --train-until on the benign part of each drive'
