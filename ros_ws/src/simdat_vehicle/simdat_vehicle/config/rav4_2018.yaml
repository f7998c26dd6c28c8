# Virtual vehicle: Toyota RAV4 2018 (XA40, 4th generation, facelift), 2.5 L 2AR-FE, U760E
# 6-speed planetary automatic transaxle with torque converter and lock-up clutch, FWD,
# P225/65 R17 tyres. Its ECUs speak opendbc's toyota_new_mc_pt DBC (vendored in dbc/).
#
# Provenance (every figure carries one tag):
# [TMC-AT] Toyota service information for the U760E automatic transaxle: gear ratios 3.300 /
#          1.900 / 1.420 / 1.000 / 0.713 / 0.608, differential 4.356 (counter gear included),
#          as found at zatonevkredit.ru/repair_manuals/raw_content/AWJFi4W9BFyj9RK37q9R. The
#          page does not name the vehicle it was written for; the ratios are the U760E's.
# [TMC-SD] Toyota U760E service data (zatonevkredit.ru/repair_manuals/raw_content/
#          AWFkGLCM48W0qXwJHhdu): stall speed in D 2330..2930 rpm, idle in N 610..710 rpm,
#          D-range shift schedule at full and at 6 % throttle.
# [LTN]    L. Weitzman, "Road beat: Toyota's RAV4 is all grown up", Lake Tahoe News, Feb 2015
#          (Toyota's specification table for the XA40): 176 hp at 6000 rpm, 172 lb-ft at
#          4100 rpm, 3,610 lb, P225/65R17, width 72.6 in; height 65.4 in from Toyota's 2013
#          reveal (141love.net report of the LA Auto Show debut).
# [TOY-ECT] Toyota ECT training text "Control of Lock-up" / "Control of Flex Lock-up" (Engine
#          & ECT ECU), reproduced at youronlinemechanic.com/control-of-lock-up/ and
#          toyotaguru.us/engine-control-systems/control-of-lockup.html: lock-up is cancelled
#          on the stop light switch, the throttle's IDL contacts closing, low coolant
#          temperature and during up- and downshifts.
# [lit]    the textbook or standard named; [est] engineering estimate for a figure Toyota does
#          not publish, typical of the vehicle class, stated as such.
name: Toyota RAV4 2018 2.5 U760E
body:
  mass_kg: 1787.0                       # [LTN] 3,610 lb = 1637 kg (US curb, no driver) + 75 kg driver + 75 kg test load (as the Golf)
  drag_coefficient: 0.35                # [est] compact SUV of this shape, 0.33..0.37
  frontal_area_m2: 2.60                 # [est] 0.85 x width 1.844 m x height 1.661 m [LTN]; 0.85 fill factor after Hucho, Aerodynamics of Road Vehicles, 4th ed. 1998
  rolling_resistance_coefficient: 0.010  # [est] EU tyre label class C..E, Reg. (EC) 1222/2009 Annex I
  tyre_rolling_radius_m: 0.351          # [lit] P225/65R17 [LTN]: (17 x 25.4 / 2 + 0.65 x 225) mm = 362 mm free radius x 0.97 dynamic factor (ETRTO)
  wheel_inertia_kgm2: 4.8               # [est] 4 x 1.2 kg m^2, 17" wheel + tyre + disc
  air_density_kgpm3: 1.225              # [lit] ISO 2533 standard atmosphere, sea level, 15 degC (FASTSim's effective value ~1.17)
  gravity_mps2: 9.80665                 # [lit] standard gravity, CGPM 1901
engine:
  displacement_m3: 0.002494             # [lit] 2AR-FE 2494 cm^3 (Toyota engine code table; "2.5 L" [LTN])
  idle_speed_rpm: 700.0                 # [TMC-SD] 610..710 rpm in N; the upper end, as in D with the converter loaded
  max_speed_rpm: 6300.0                 # [est] fuel cut-off just above rated speed (6000 rpm [LTN])
  inertia_kgm2: 0.25                    # [est] crank train + drive plate + converter pump and fluid
  # Full-load curve through [LTN]'s two points: 233 Nm at 4100 rpm (172 lb-ft) and 131 kW at
  # 6000 rpm (176 hp, so 208.5 Nm); the rest [est]: a naturally aspirated 4-cylinder's shape.
  full_load_speed_rpm: [700.0, 1000.0, 2000.0, 3000.0, 4100.0, 5000.0, 6000.0, 6300.0]
  full_load_torque_nm: [165.0, 180.0, 200.0, 218.0, 233.0, 226.0, 208.5, 196.0]
  fmep_coefficients_bar: [0.97, 0.15, 0.05]  # [lit] Heywood 1988 eq. 13.15 (4-cylinder SI engines, 845..2000 cm^3; extrapolated)
  indicated_efficiency: 0.36            # [lit] gross indicated efficiency of a port-injected SI engine, Heywood 1988 ch. 9
  fuel_lower_heating_value_jpkg: 43.0e+6 # [lit] gasoline LHV 42..44 MJ/kg, Heywood 1988 App. D
  fuel_cut_min_speed_rpm: 1100.0        # [est] overrun fuel cut-off re-entry speed
  throttle_progression: 3.0             # [est] as the Golf: shape of throttle -> air charge
transmission:
  gear_ratios: [3.300, 1.900, 1.420, 1.000, 0.713, 0.608]   # [TMC-AT]
  final_drive_ratios: [4.356, 4.356, 4.356, 4.356, 4.356, 4.356]  # [TMC-AT] differential incl. counter gear
  efficiency: 0.92                      # [est] planetary AT + pump + final drive, converter locked or not counted here
  shift_duration_s: 0.60                # [est] clutch-to-clutch shift of a planetary AT, 0.5..0.8 s
  torque_interruption_depth: 0.3        # [est] torque-phase dip of a clutch-to-clutch shift
  shock_frequency_hz: 4.0               # [lit] first driveline mode 2..8 Hz, Kiencke & Nielsen 2005 ch. 8
  shock_damping_ratio: 0.25             # [est] the converter and mounts damp more than a dry DCT
  shock_amplitude_fraction: 0.2         # [est]
  min_engine_speed_rpm: 1000.0          # [est] lugging limit in gears >= 2
  torque_reserve_fraction: 0.90         # [est] a gear is infeasible above 90 % of full load
  shift_dwell_s: 1.0                    # [est] a line crossing must hold this long (filters pedal noise), as the Golf
  reversal_lockout_s: 2.0               # governor: no unforced A->B->A within 2 s (issue 13 section 5)
  shift_schedule:
    # D range. Upshift lines: midpoints of [TMC-SD]'s ranges at 6 % and at full throttle
    # (1->2 10..20 / 45..55, 2->3 20..30 / 85..95, 3->4 25..40 / 120..130, 4->5 45..60 /
    # 175..185, 5->6 60..70 km/h / not reached at full throttle, so [est] above top speed).
    pedal_points: [0.06, 1.0]
    upshift_speed_kmh: [[15.0, 50.0], [25.0, 90.0], [32.5, 125.0], [52.5, 180.0], [65.0, 230.0]]
    # Downshift lines 2->1 .. 6->5 [est]: 0.6..0.8 of the upshift speed at light throttle and
    # 0.8..0.9 at full, the hysteresis of Toyota's A750E/A761E service data (e.g. A761E
    # closed throttle 5->6 65..71, 6->5 52..57 km/h; jdmfsm.info rm0000014bs000x).
    downshift_speed_kmh: [[10.0, 40.0], [17.0, 75.0], [22.0, 105.0], [38.0, 160.0], [50.0, 210.0]]
    kick_down_pedal: 0.8                # [est]
torque_converter:
  # Capacity factor at stall from [TMC-SD]: stall 2630 rpm (middle of 2330..2930) against the
  # full-load torque there (~215 Nm from the curve above): 2630 / sqrt(215) = 179.
  # Stall torque ratio 1.9 [lit]: 3-element converters 1.8..2.2 (e.g. Mazda FN4A-EL 2.12,
  # Suzuki M13 AT 1.9..2.1 service data). Shape over the speed ratio [est], typical of SAE
  # J643 performance curves: K flat to SR 0.5, rising steeply towards coupling; TR falls
  # linearly to 1 at the coupling point (~0.85).
  speed_ratio_points: [0.0, 0.3, 0.5, 0.7, 0.8, 0.85, 0.9, 0.95]
  capacity_factor_rpm_per_sqrt_nm: [179.0, 179.0, 182.0, 192.0, 205.0, 215.0, 240.0, 320.0]
  torque_ratio: [1.9, 1.6, 1.4, 1.15, 1.02, 1.0, 1.0, 1.0]
  coast_speed_ratio: 0.95               # [est] pump slower than turbine when the wheels drive
  lockup_min_gear: 3                    # [est] lock-up (Toyota "flex lock-up") from 3rd up
  lockup_on_speed_kmh: 35.0             # [est]
  lockup_off_speed_kmh: 28.0            # [est] hysteresis
  # Lock-up closes as a controlled slip, not at once: the TCM raises the lock-up apply
  # pressure gradually through a half-clutch state until it couples (Nissan/Infiniti A/T
  # service manual, "Smooth Lock-up Control", e.g. 2008 Infiniti EX35; Volvo TCM: lock-up
  # solenoid driven linearly). No published U760E engagement time was found, so [est], within
  # two bounds: >= J dw / T_max = 0.25 x 179 rad/s / 233 Nm = 0.19 s for the largest slip
  # speed at lock-up on rav4_scenario.yaml (bench/rav4_shift_rate.py), and well under the 10 s
  # of > 100 rpm slip after a lock-up command at which an OBD monitor sets P0741 (Saab 9-3
  # A/T service data).
  lockup_engagement_s: 1.0              # [est] slip speed falls linearly to 0 over this time
  # Toyota's ECT ECU cancels lock-up when the stop light switch comes on and when the
  # throttle's idle contacts close [TOY-ECT]: off the accelerator the engine runs on the open
  # converter (coast_speed_ratio below the turbine), and lock-up closes again, as above,
  # once the driver is back on it.
  lockup_release_off_pedal: true
  slip_time_constant_s: 0.2             # [est] engine + pump settling while the converter slips
brake:
  front_piston_diameter_m: 0.060        # [est] single-piston floating caliper, compact SUV
  rear_piston_diameter_m: 0.038         # [est]
  front_effective_radius_m: 0.130       # [est] 296 mm front disc
  rear_effective_radius_m: 0.125        # [est] 281 mm rear disc
  pad_friction_coefficient: 0.38        # [lit] 0.35..0.45 for organic pads, Limpert 2011 ch. 2
  road_friction_coefficient: 1.0        # [lit] dry asphalt peak, Limpert 2011
can:
  dbc: toyota_new_mc_pt.dbc             # opendbc 0.3.1 (MIT), generator/toyota, IMPORTs resolved
  # The DBC names no senders we run and no cycle times. Rates [OP]: the message rates
  # openpilot's Toyota CarState expects (opendbc/openpilot selfdrive/car/toyota/carstate.py,
  # CANParser checks: ENGINE_RPM 42 Hz, GAS_PEDAL 33 Hz, GEAR_PACKET 1 Hz, WHEEL_SPEEDS 80 Hz,
  # BRAKE_MODULE 40 Hz). Checksums: opendbc's Toyota scheme, on messages with a CHECKSUM byte.
  messages:
    ENGINE_RPM: {sender: POWERTRAIN, cycle_time_ms: 24.0}               # [OP] 42 Hz
    GAS_PEDAL: {sender: POWERTRAIN, cycle_time_ms: 30.0, checksum: toyota}  # [OP] 33 Hz
    GEAR_PACKET: {sender: POWERTRAIN, cycle_time_ms: 1000.0}            # [OP] 1 Hz
    WHEEL_SPEEDS: {sender: BRAKE, cycle_time_ms: 12.5}                  # [OP] 80 Hz
    BRAKE_MODULE: {sender: BRAKE, cycle_time_ms: 25.0}                  # [OP] 40 Hz
    SPEED: {sender: BRAKE, cycle_time_ms: 30.0, checksum: toyota}       # [est] not in [OP]'s list
