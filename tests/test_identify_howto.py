"""docs/identify.md's command block, run as written (with `simdat` the checkout's command) in
a scratch copy of the paths it uses: it must identify the simulated Golf's 7 gears and then
evaluate the identified profile on the rest of the drive without error."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def _block() -> str:
    text = (ROOT / 'docs/identify.md').read_text()
    return text.split('<!-- howto-identify -->', 1)[1].split('```sh', 1)[1].split('```')[0]


def test_howto_block_runs(tmp_path: Path) -> None:
    script = 'simdat() { "$PYTHON" -m simdat_supervisor.cli "$@"; }\nset -euo pipefail\n'
    script += _block()
    for name in ('tests', 'ros_ws'):  # the block's relative paths, read-only
        (tmp_path / name).symlink_to(ROOT / name)
    env = {**os.environ, 'PYTHON': sys.executable}
    done = subprocess.run(['bash', '-c', script], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=900, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert re.search(r'gears: 7 \(BIC', done.stdout), done.stdout[-2000:]
    profile = yaml.safe_load((tmp_path / 'my_car_profile.yaml').read_text())
    assert len(profile['kinematic']['engine']['gear_ratios']) == 7
    assert (tmp_path / 'my_car_preset.yaml').is_file()
    assert 'kinematic' in done.stdout  # the eval printed its per-rule table
