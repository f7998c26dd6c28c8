# The mini suite CI builds and verifies (tests/test_dataset.py): both presets, a benign drive
# and three attack kinds (injection, masquerade, suspension), one rain level, one seed, 4 s
# runs with the attacks moved to t = 2 s for 1 s.
name: mini
duration_s: 4.0
seeds: [1]
weather:
  light_rain: 2.0          # AMS: light rain < 2.5 mm/h
presets:
  golf: flooding
  rav4: rav4_scenario
attacks: [benign, flooding, rpm_spoof, suspension]
attack_window: {start_tick: 100, duration_ticks: 50}
