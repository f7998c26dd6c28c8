"""Where the packaged demo scenario lives (the drive `simdat run` shows by default)."""

from __future__ import annotations

from pathlib import Path

SCENARIOS_DIR = Path(__file__).with_name('config') / 'scenarios'
DEMO_SCENARIO_PATH = SCENARIOS_DIR / 'demo.yaml'
