# The standard benchmark suite (`simdat dataset build --suite standard --out DIR`): every
# shipped attack scenario and a benign drive, on both vehicle presets where the preset's CAN
# database carries the attacked messages, at 3 rain levels, 10 seeds, 20 s each (the attacks
# run from t = 10 s for 5 s, as shipped). Format: simdat_supervisor/dataset/suites.py.
name: standard
duration_s: 20.0
seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
weather:                   # rain rate [mm/h]; AMS Glossary of Meteorology, "rain":
  dry: 0.0
  light_rain: 2.0          # light: < 2.5 mm/h (the shipped scenarios' rain)
  heavy_rain: 16.0         # heavy: > 7.6 mm/h
presets:
  golf: flooding           # the kinematic 90 km/h drive every shipped attack scenario shares
  rav4: rav4_scenario      # the RAV4 2018 drive of simdat_vehicle/config/rav4_scenario.yaml
attacks: [benign, brake_spoof, bus_off, flooding, fuzzing, ghost_target, replay, rpm_spoof,
          rpm_spoof_ramp, secoc_forgery, secoc_replay, speed_spoof, suspension]
