# ROAD dataset vehicle (ORNL dynamometer captures; Verma et al., PLoS ONE 19(1) e0296879, 2024).
# No DBC: ids are anonymised. Decoded here:
# - 0x6E0: four 16-bit big-endian wheel speeds (shared/data/README.md). Unit assumed 0.01 km/h
#   (raw ~900 while driving = 9 km/h on the dyno); only their agreement matters to the rule.
# - 0x0D0 bytes 5-6 big endian: a vehicle speed, found by correlation with the mean wheel speed
#   on the benign start of correlated_signal_attack_1 (r = 0.9998, raw = 1.152 x wheel raw);
#   scaled here to the wheel unit.
# Everything else is learned byte by byte (auto_byte_fields): per-id byte states and alive
# counters (e.g. 0x0D0 byte 0 steps by 8 modulo 128).
# No engine speed or gear is known, so the engine coupling (eq. 4) is disabled; the
# wheel-to-wheel consistency rule is enabled.
name: road
auto_byte_fields: true
signals:
  - {name: WheelSpeed1, id: 0x6E0, start_bit: 7, length: 16, byte_order: big_endian,
     scale: 0.01, unit: km/h}
  - {name: WheelSpeed2, id: 0x6E0, start_bit: 23, length: 16, byte_order: big_endian,
     scale: 0.01, unit: km/h}
  - {name: WheelSpeed3, id: 0x6E0, start_bit: 39, length: 16, byte_order: big_endian,
     scale: 0.01, unit: km/h}
  - {name: WheelSpeed4, id: 0x6E0, start_bit: 55, length: 16, byte_order: big_endian,
     scale: 0.01, unit: km/h}
  - {name: VehicleSpeed0D0, id: 0x0D0, start_bit: 47, length: 16, byte_order: big_endian,
     scale: 0.00868, unit: km/h}
periodicity: {min_frames: 20, aperiodic_jitter_fraction: 0.5}
range: {margin_fraction: 0.1}
burst: {window_s: 0.1, count_margin: 2}
# What is fitted, and on what: every tolerance is learned from benign training frames only,
# by `simdat ids train LOG... --labels metadata.json` (the benign starts before each injection,
# pooled: that is config/road_model.json) or `simdat ids eval LOG --labels M` / `--train-until
# S` (the capture's own benign start); the model JSON records the training logs, their sha256,
# frame counts and time span. Fitted: per-id period and early/late clock-offset tolerances and
# whether an id keeps one frame per slot (rules/clock_offset.py; the grid phase is acquired
# on the data checked), per-id burst counts, DLC ranges, alive counters (rules/range_rule.py),
# byte states and how many bytes of a frame must leave them for an alert (cross-validated over
# the training captures, one left out at a time; off with a single capture), the wheel-spread
# tolerance (rules/wheel_consistency.py). Chosen without data: the tail
# parameters below (1e-6 false alarms per frame and check, an order below the 0.01 % goal;
# an exponential tail on the largest 10 %), the 0.5 s tracking block, the 1 s alert-event gap,
# the burst window and count margin, min_frames and the aperiodic jitter fraction.
# clock_drift (the CUSUM of each id's grid phase steps, rules/clock_offset.py) is off: with it
# on, a model trained on two benign starts alarms on one id of the third capture's benign
# start in two of the three cases (`python bench/clock_drift.py`: training data only), so it
# would not carry over to captures of other days.
# Held-out check of the whole fit: section: `simdat ids crossval ROAD_DIR --inject 200
# --masquerade 20` (train on two benign starts, run over the third's; replays and masquerades
# inserted there for the detection side; training data only). `python bench/crossval_sweep.py`
# compared 16 alternatives by it: none had fewer false events without flagging fewer replays
# and masqueraded frames, so these settings stay as chosen without data.
fit: {method: tail, false_alarm_per_frame: 1.0e-6, tail_fraction: 0.1,
      periodicity: clock_offset, offset_block_s: 0.5, event_gap_s: 1.0, clock_drift: false}
kinematic:
  engine: {enabled: false}
  consistency_groups:
    - {name: wheel_speeds, signals: [WheelSpeed1, WheelSpeed2, WheelSpeed3, WheelSpeed4],
       max_age_s: 0.05}
