"""`simdat ids score` on the ROAD captures with the built-in IDS as an "external" detector.

For each capture: the shipped model's alerts (road_profile.yaml + road_model.json) exported as
a flag file (frame_index, arbitration_id, flag) and as a score file (time_s, can_id, score =
the largest |residual| / threshold of the frame's alerts), then scored by `simdat ids score`
with the ROAD labels. The flag figures equal `simdat ids eval`'s 'overall' row per frame
(tests/test_ids_score.py checks it); events differ from eval's because score merges all the
file's alerts on an id into one stream, eval counts events per rule. Prints figures only.

Run: bash -c '. tools/env.sh && python bench/ids_score.py [OUT_DIR]'
"""

from __future__ import annotations

import csv
import json
import sys
import tempfile
from contextlib import redirect_stdout
from io import StringIO
from pathlib import Path

from common import shared_data

from simdat_ids.cli import main as ids_main
from simdat_ids.detection.detector import Detector
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import load_profile
from simdat_ids.evaluation.log_reader import read_log

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'ros_ws/src/simdat_ids/simdat_ids/config'


def _score(argv: list[str]) -> dict:
    buffer = StringIO()
    with redirect_stdout(buffer):
        assert ids_main(['score', *argv, '--json']) == 0
    return json.loads(buffer.getvalue())


def main() -> int:
    road = shared_data('road')
    if not (road / 'metadata.json').exists():
        print(f'ROAD data not found at {road}')
        return 1
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix='ids_score'))
    out.mkdir(parents=True, exist_ok=True)
    profile = load_profile(CONFIG / 'road_profile.yaml')
    model = Model.load(CONFIG / 'road_model.json')
    print(f'{"capture":<28} {"file":<6} {"TPR":>7} {"FPR":>8} {"precision":>9} '
          f'{"latency_s":>9} {"events":>6} {"false":>6} {"ROC_AUC":>7} {"PR_AUC":>7}')
    for log in sorted(road.glob('*_attack_1.log')):
        batch, _ = read_log(log)
        best: dict[int, float] = {}
        for c in Detector(profile, model).detect_columns(batch):
            for k, r, t in zip(c.frame_index.tolist(), c.residual.tolist(),
                               c.threshold.tolist(), strict=True):
                best[k] = max(best.get(k, 0.0), abs(r) / t if t else 1.0)
        ids = batch.arbitration_id
        flag_path, score_path = out / f'{log.stem}_flags.csv', out / f'{log.stem}_scores.csv'
        with flag_path.open('w', newline='') as fh:
            w = csv.writer(fh)
            w.writerow(['frame_index', 'arbitration_id', 'flag'])
            w.writerows([k, f'0x{int(ids[k]):03X}', 1] for k in sorted(best))
        with score_path.open('w', newline='') as fh:
            w = csv.writer(fh)
            w.writerow(['time_s', 'can_id', 'score'])
            w.writerows([f'{int(batch.time_ns[k]) / 1e9:.6f}', int(ids[k]), v]
                        for k, v in sorted(best.items()))
        labels = ['--labels', str(road / 'metadata.json')]
        for kind, path, extra in (('flag', flag_path, []),
                                  ('score', score_path,
                                   ['--out', str(out / f'{log.stem}_curves.png')])):
            doc = _score(['--alerts', str(path), str(log), *labels, *extra])
            (row,) = doc['attacks'].values()

            def f(x: float | None, spec: str) -> str:
                return '-' if x is None else format(x, spec)
            print(f'{log.stem:<28} {kind:<6} {f(row["tpr"], ".4f"):>7} '
                  f'{f(row["fpr"], ".5f"):>8} {f(row["precision"], ".4f"):>9} '
                  f'{f(row["latency_s"], ".4f"):>9} {row["alert_events"]:>6} '
                  f'{row["false_alert_events"]:>6} {f(row["roc_auc"], ".4f"):>7} '
                  f'{f(row["pr_auc"], ".4f"):>7}')
    print(f'files and curves: {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
