"""Per-frame scoring of alerts against labels, and ROAD labels from metadata.json.

ROAD labelling choice: a frame is positive iff its time relative to the first frame of the
capture lies in ``injection_interval`` (inclusive), its id equals ``injection_id`` (any id when
that is 'XXX') and its payload matches ``injection_data_str`` nibble by nibble ('X' = any).
So genuine frames of the attacked id that keep flowing during the injection are negatives,
and for fuzzing only the FFFFFFFFFFFFFFFF frames are positives. "First frame" is the first
line of the log, including lines the reader rejects (the metadata counts from the capture).
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simdat_ids.detection.alerts import RULE_NAMES, AlertColumns
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.errors import LogFormatError


@dataclass(frozen=True)
class RoadAttack:
    """A ROAD capture's labelled injection: name, interval [s], id and payload mask."""
    name: str
    interval_s: tuple[float, float]
    injection_id: int | None  # None = any id (fuzzing)
    payload_mask: str  # 16 nibbles, 'X' = untouched


@dataclass(frozen=True)
class Score:
    """Per-frame figures of one rule: positives, negatives, true/false positives, latency [s]."""
    name: str
    positives: int
    negatives: int
    true_positives: int
    false_positives: int
    latency_s: float  # first alerted positive frame minus attack onset; NaN if none

    @property
    def tpr(self) -> float:
        """True-positive rate (NaN without positives)."""
        return self.true_positives / self.positives if self.positives else float('nan')

    @property
    def fpr(self) -> float:
        """False-positive rate (NaN without negatives)."""
        return self.false_positives / self.negatives if self.negatives else float('nan')

    @property
    def precision(self) -> float:
        """Precision (NaN when nothing was flagged)."""
        flagged = self.true_positives + self.false_positives
        return self.true_positives / flagged if flagged else float('nan')


def parse_injection_id(raw: object, where: str) -> int | None:
    """A ROAD ``injection_id``: hex with or without ``0x``; all ``X`` (e.g. 'XXX') = any id.

    Only the digits after an optional ``0x`` prefix are read, so '0x6e0' is id 0x6E0 and not
    a wildcard because of the x of its prefix.
    """
    text = str(raw).strip()
    digits = text[2:] if text[:2].lower() == '0x' else text
    if digits and set(digits.upper()) == {'X'}:
        return None
    try:
        return int(digits, 16)
    except ValueError as err:
        raise LogFormatError(f'{where}: injection_id {text!r} is neither hex nor XXX') from err


def road_capture(metadata_path: str | Path, log_name: str) -> RoadAttack | None:
    """The metadata entry of a capture, found by its file name (e.g. fuzzing_attack_1.log):
    its labelled injection, or None for a benign capture (an entry without
    ``injection_interval``, such as the ``train`` drive).

    Two layouts are read. The processed one (``../shared/data/road/metadata.json``) has
    sections ``train`` (one entry, or entries by name), ``test`` and ``validation`` (entries
    by name), each entry naming its log by ``path``. ROAD's own ``capture_metadata.json``
    has the entries at the top, keyed by the capture's file stem. Sections and entries are
    searched in sorted order, so a name that two sections share resolves the same way every
    time.
    """
    path = Path(metadata_path)
    doc = _metadata(path)
    found, attack = _lookup(doc, path, Path(log_name).name)
    if not found:
        raise LogFormatError(f'{path}: no entry whose path ends in {Path(log_name).name} '
                             f'(sections searched: {", ".join(sorted(doc)) or "none"})')
    return attack


def road_attack(metadata_path: str | Path, log_name: str) -> RoadAttack:
    """``road_capture`` for a capture that must carry an injection (LogFormatError naming
    the capture when the metadata calls it benign)."""
    attack = road_capture(metadata_path, log_name)
    if attack is None:
        raise LogFormatError(f'{metadata_path}: {Path(log_name).name} is a benign capture '
                             '(no injection_interval): nothing to score against labels')
    return attack


def road_captures(road_dir: Path) -> list[tuple[Path, RoadAttack | None]]:
    """The ``*.log`` captures of a ROAD folder (sorted by name) that its ``metadata.json``
    describes, each with its injection (None: benign); a log it does not describe is left
    out with a ``warning:`` line on standard error."""
    path = road_dir / 'metadata.json'
    doc = _metadata(path)
    described: list[tuple[Path, RoadAttack | None]] = []
    for log in sorted(road_dir.glob('*.log')):
        found, attack = _lookup(doc, path, log.name)
        if found:
            described.append((log, attack))
        else:
            print(f'warning: {log.name}: not described by {path}, left out', file=sys.stderr)
    return described


def _metadata(path: Path) -> dict[str, object]:
    try:
        doc = json.loads(path.read_text())
        if not isinstance(doc, dict):
            raise TypeError(f'the top level is a {type(doc).__name__}, not a mapping')
    except (OSError, ValueError, TypeError) as err:  # ValueError: binary, not JSON
        reason = ' '.join(str(err).split())[:120]
        raise LogFormatError(f'{path}: not a ROAD metadata.json: {reason}') from err
    return doc


def _lookup(doc: dict[str, object], path: Path, file_name: str
            ) -> tuple[bool, RoadAttack | None]:
    """(whether an entry names ``file_name``, the injection of the first that does)."""
    for where, entry in _entries(doc):
        named = entry.get('path')
        if (Path(str(named)).name if named is not None else f'{where[-1]}.log') == file_name:
            return True, _attack(entry, where[-1], f'{path}: {".".join(where)}')
    return False, None


_ENTRY_KEYS = frozenset({'path', 'injection_interval', 'elapsed_sec', 'injection_id'})


def _entries(doc: dict[str, object]) -> list[tuple[tuple[str, ...], dict[str, object]]]:
    """(where, entry) of every capture entry: a mapping with an entry's keys is an entry,
    any other mapping a section of entries."""
    out: list[tuple[tuple[str, ...], dict[str, object]]] = []
    for key in sorted(doc):
        value = doc[key]
        if not isinstance(value, dict):
            continue
        if _ENTRY_KEYS.intersection(value):
            out.append(((str(key),), value))
            continue
        out += [((str(key), str(name)), entry) for name, entry in sorted(value.items())
                if isinstance(entry, dict)]
    return out


def _attack(entry: dict[str, object], name: str, where: str) -> RoadAttack | None:
    interval = entry.get('injection_interval')
    if interval is None:
        return None
    try:
        start, end = (float(x) for x in interval)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as err:
        raise LogFormatError(f'{where}.injection_interval: must be [start, end] in seconds, '
                             f'got {interval!r}') from err
    if not start <= end:
        raise LogFormatError(f'{where}.injection_interval: {interval!r} ends before it starts')
    missing = [key for key in ('injection_id', 'injection_data_str') if key not in entry]
    if missing:
        raise LogFormatError(f'{where}: an injection_interval without {" and ".join(missing)}')
    return RoadAttack(
        name=name,
        interval_s=(start, end),
        injection_id=parse_injection_id(entry['injection_id'], where),
        payload_mask=str(entry['injection_data_str']).upper().ljust(16, 'X'),
    )


def road_labels(batch: FrameBatch, attack: RoadAttack, capture_start_ns: int) -> np.ndarray:
    """Per-frame labels: in the injection interval, the injected id and the payload mask."""
    rel_s = (batch.time_ns - capture_start_ns) * 1e-9
    start, end = attack.interval_s
    label = (rel_s >= start - 1e-7) & (rel_s <= end + 1e-7)
    if attack.injection_id is not None:
        label &= batch.arbitration_id == attack.injection_id
    nibbles = np.empty((len(batch), 16), np.uint8)
    nibbles[:, 0::2] = batch.data >> 4
    nibbles[:, 1::2] = batch.data & 0xF
    for k, ch in enumerate(attack.payload_mask[:16]):
        if ch != 'X':
            label &= nibbles[:, k] == int(ch, 16)
    return label


def flagged(columns: list[AlertColumns], n: int, rule: int | None = None) -> np.ndarray:
    """Per-frame flags of the given rule (or of any rule) from alert columns."""
    hit = np.zeros(n, bool)
    for col in columns:
        if rule is None or col.rule == rule:
            hit[col.frame_index] = True
    return hit


def score(
    name: str, hit: np.ndarray, label: np.ndarray, time_ns: np.ndarray, onset_ns: int | None,
    scored: np.ndarray | None = None,
) -> Score:
    """Per-frame confusion counts over the ``scored`` frames (default all)."""
    mask = np.ones(label.shape[0], bool) if scored is None else scored
    h, y = hit[mask], label[mask]
    tp = int(np.count_nonzero(h & y))
    fp = int(np.count_nonzero(h & ~y))
    latency = float('nan')
    if onset_ns is not None and tp:
        first = int(time_ns[mask][h & y].min())
        latency = (first - onset_ns) * 1e-9
    return Score(name, int(y.sum()), int((~y).sum()), tp, fp, latency)


def score_rules(
    columns: list[AlertColumns], label: np.ndarray, time_ns: np.ndarray,
    onset_ns: int | None, scored: np.ndarray | None = None,
) -> list[Score]:
    """One score per rule set, then 'overall' (any rule)."""
    n = label.shape[0]
    out = [
        score(RULE_NAMES[col.rule], flagged([col], n), label, time_ns, onset_ns, scored)
        for col in columns
    ]
    out.append(score('overall', flagged(columns, n), label, time_ns, onset_ns, scored))
    return out
