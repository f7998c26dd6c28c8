"""Read a benchmark suite: its manifest, and every run's frames, labels and attack windows.

A suite is what ``simdat dataset build`` writes (simdat_supervisor/dataset/) and ``simdat
dataset verify`` regenerates; this module only reads it, so a detector benchmark below the
supervisor can iterate it. Format ``simdat-suite`` version 1, one folder::

    DIR/
      suite.json            the suite manifest (below); canonical JSON, sorted keys
      DATASHEET.md          generated from suite.json: contents, label semantics, counts, limits
      build.json            wall time, workers and host of this build: the one file that is
                            neither hashed nor compared
      scenarios/<run_id>.yaml   the exact scenario file of each run
      runs/<run_id>/
        frames.log          candump -L of every delivered frame, bus order; time = simulated
                            bus time after the epoch 0 (1970-01-01 UTC), microseconds
        labels.parquet      ground truth per frame (below)
        manifest.json       the run's own manifest (recording and stream SHA-256, tick count)
        parquet/*.parquet   the run's Parquet tables as ``simdat run`` writes them:
                            can_frames (observed: frame_index, tick, bus_time_ns, queued_tick,
                            queued_time_ns, arbitration_id, is_extended_id, dlc, data),
                            frame_labels, attack_labels (attack runs), ground_truth, ...

``labels.parquet`` has one row per delivered frame, in bus order, aligned with
``can_frames.parquet`` and ``frames.log`` line by line:

- ``frame_index`` (uint64): index of the frame in the run, bus order;
- ``bus_time_ns`` (int64, ns) and ``arbitration_id`` (uint32): the frame, as in can_frames;
- ``queued_tick`` (uint64): the tick in which its sender queued it;
- ``sender`` (string): the ECU that really sent it (ground truth); 'attacker' for injections;
- ``label`` (bool): positive iff ``sender == 'attacker'`` (the rule ``simdat ids sim-eval``
  scores by);
- ``attack`` (string): the attack type the attacker ran in ``queued_tick`` ('none' outside
  any attack and in benign runs), so a positive frame's class is its ``attack``.

A suspension attack injects nothing: its runs have no positive frame, and its ground truth is
the run's attack window (``windows`` below: onset, end, the silenced ECU), as sim-eval scores
it (the ids that ECU sent before the onset).

``suite.json``::

    {"format": "simdat-suite", "format_version": 1, "suite": NAME,
     "definition": {...},            # the suite definition (simdat_supervisor/dataset/suites.py)
     "definition_sha256": HEX,       # SHA-256 of its canonical JSON
     "mode": "inprocess", "duration_s": S,
     "runs": [                       # sorted by run_id
       {"run_id": "golf-flooding-dry-s01", "preset": "golf", "vehicle": VEHICLE_PRESET,
        "attack": "flooding",        # an attack type of simdat_ids.attacks, or 'benign'
        "variant": "flooding",       # the shipped scenario the attack came from
        "weather": "dry", "rain_mm_h": 0.0, "seed": 1, "ticks": 1000,
        "tick_period_ns": 20000000, "clients": ["attacker", "brake", ...],
        "scenario_sha256": HEX,      # scenario digest (simdat_vehicle.scenario.digest)
        "recording_sha256": HEX,     # the run's rosbag2 recording, as its manifest says
        "frames": N, "positives": P,
        "windows": [{"attack": "flooding", "onset_ns": NS, "end_ns": NS,
                     "suspended_ecu": ""}],
        "files": {"frames.log": {"bytes": B, "sha256": HEX}, ...}},   # paths in the run folder
       ...],
     "unavailable": [{"preset": "rav4", "attack": "rpm_spoof", "reason": "..."}],
     "files": {"DATASHEET.md": {...}, "scenarios/<run_id>.yaml": {...}},
     "suite_sha256": HEX}            # SHA-256 of this document's canonical JSON without it

Nothing in suite.json or DATASHEET.md depends on the wall clock, the host or the output
folder: two builds of one suite give the same bytes. Use :func:`load_suite`, then iterate
``suite.runs`` (or :meth:`Suite.select`); :meth:`SuiteRun.sim_run` gives the run as a
:class:`~simdat_ids.evaluation.sim_run.SimRun`, so sim-eval's and ``simdat ids score``'s
scoring apply to it unchanged.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from simdat_ids.errors import InputError
from simdat_ids.evaluation.sim_eval import AttackWindow
from simdat_ids.evaluation.sim_run import SimRun

FORMAT = 'simdat-suite'
FORMAT_VERSION = 1
SUITE_MANIFEST = 'suite.json'
DATASHEET = 'DATASHEET.md'
BUILD_INFO = 'build.json'
RUNS_FOLDER = 'runs'
SCENARIOS_FOLDER = 'scenarios'
CANDUMP_FILE = 'frames.log'
LABELS_FILE = 'labels.parquet'
RUN_MANIFEST_FILE = 'manifest.json'
PARQUET_FOLDER = 'parquet'
FRAMES_TABLE = f'{PARQUET_FOLDER}/can_frames.parquet'
ATTACK_TABLE = f'{PARQUET_FOLDER}/attack_labels.parquet'
BENIGN = 'benign'
NO_ATTACK = 'none'
ATTACKER = 'attacker'
HASH_CHUNK_BYTES = 1 << 20


class SuiteError(InputError):
    """A suite folder that is not one, or whose manifest or files are wrong (names the file)."""


def canonical_json(doc: Any) -> str:
    """The canonical text of a manifest document: sorted keys, indent 1, a final newline."""
    return json.dumps(doc, sort_keys=True, indent=1, ensure_ascii=False, allow_nan=False) + '\n'


def document_sha256(doc: dict[str, Any]) -> str:
    """SHA-256 (hex) of a suite manifest's canonical JSON without its ``suite_sha256`` key."""
    body = {k: v for k, v in doc.items() if k != 'suite_sha256'}
    text = json.dumps(body, sort_keys=True, separators=(',', ':'), ensure_ascii=False,
                      allow_nan=False)
    return hashlib.sha256(text.encode('utf-8')).hexdigest()


def file_sha256(path: Path) -> str:
    """SHA-256 (hex) of a file's bytes, read in chunks."""
    digest = hashlib.sha256()
    with path.open('rb') as stream:
        while chunk := stream.read(HASH_CHUNK_BYTES):
            digest.update(chunk)
    return digest.hexdigest()


@dataclass(frozen=True)
class FileEntry:
    """One file of the suite as the manifest records it: size [bytes] and SHA-256."""
    bytes: int
    sha256: str


@dataclass(frozen=True, eq=False)
class FrameLabels:
    """Ground truth of a run's delivered frames, bus order (see the module docstring)."""
    label: np.ndarray  # bool per frame: sender is the attacker
    attack: np.ndarray  # str per frame: attack type in the frame's queued tick, or 'none'
    sender: np.ndarray  # str per frame
    queued_tick: np.ndarray  # int64 per frame


@dataclass(frozen=True)
class SuiteRun:
    """One run of a suite: its parameters, hashes, attack windows and file paths."""

    suite_dir: Path
    run_id: str
    preset: str
    vehicle: str
    attack: str  # attack type, or 'benign'
    variant: str  # the shipped scenario it came from
    weather: str
    rain_mm_h: float
    seed: int
    ticks: int
    tick_period_ns: int
    clients: tuple[str, ...]
    scenario_sha256: str
    recording_sha256: str
    frame_count: int
    positives: int
    windows: tuple[AttackWindow, ...]
    files: dict[str, FileEntry]

    @property
    def path(self) -> Path:
        """The run's folder in the suite."""
        return self.suite_dir / RUNS_FOLDER / self.run_id

    @property
    def candump_path(self) -> Path:
        """The run's candump -L log."""
        return self.path / CANDUMP_FILE

    @property
    def frames_path(self) -> Path:
        """The run's observed frames table (can_frames.parquet)."""
        return self.path / FRAMES_TABLE

    @property
    def labels_path(self) -> Path:
        """The run's per-frame ground truth (labels.parquet)."""
        return self.path / LABELS_FILE

    @property
    def scenario_path(self) -> Path:
        """The exact scenario file of the run."""
        return self.suite_dir / SCENARIOS_FOLDER / f'{self.run_id}.yaml'

    def frames(self) -> Any:
        """The delivered frames in bus order as a FrameBatch (from can_frames.parquet)."""
        from simdat_ids.detection.frames import FrameBatch
        table = _read_table(self.frames_path, ('bus_time_ns', 'arbitration_id', 'data',
                                               'is_extended_id'))
        return FrameBatch.from_arrays(np.asarray(table['bus_time_ns'], np.int64),
                                      np.asarray(table['arbitration_id'], np.uint32),
                                      list(table['data']),
                                      np.asarray(table['is_extended_id'], bool))

    def labels(self) -> FrameLabels:
        """The per-frame ground truth (from labels.parquet)."""
        table = _read_table(self.labels_path, ('label', 'attack', 'sender', 'queued_tick'))
        labels = FrameLabels(np.asarray(table['label'], bool),
                             np.array(table['attack'], dtype=object),
                             np.array(table['sender'], dtype=object),
                             np.asarray(table['queued_tick'], np.int64))
        if len(labels.label) != self.frame_count:
            raise SuiteError(f'{self.labels_path}: {len(labels.label)} rows, the manifest says '
                             f'{self.frame_count} frames')
        return labels

    def attack_states(self) -> tuple[Any, ...]:
        """The attacker's state per tick (empty for a benign run), as AttackState records."""
        from simdat_ids.attacks.attacker_client import AttackState
        path = self.path / ATTACK_TABLE
        if self.attack == BENIGN and not path.exists():
            return ()
        table = _read_table(path, ('tick', 'attack', 'active', 'frames_injected',
                                   'suspended_ecu'))
        return tuple(AttackState(int(t), int(a), bool(on), int(n), str(e)) for t, a, on, n, e
                     in zip(table['tick'], table['attack'], table['active'],
                            table['frames_injected'], table['suspended_ecu'], strict=True))

    def sim_run(self) -> SimRun:
        """The run as a SimRun (no IDS states), for sim-eval and ``ids score`` scoring."""
        frames = self.frames()
        labels = self.labels()
        if len(frames) != len(labels.label):
            raise SuiteError(f'{self.path}: {len(frames)} frames but {len(labels.label)} '
                             'label rows')
        return SimRun(self.path, self.seed, self.tick_period_ns, self.ticks, self.variant,
                      self.clients, frames, labels.sender, labels.queued_tick, (),
                      self.attack_states(), self.recording_sha256)


@dataclass(frozen=True)
class Unavailable:
    """A (preset, attack) pair the suite could not include, and why."""
    preset: str
    attack: str
    reason: str


@dataclass(frozen=True)
class Suite:
    """A loaded suite: name, definition digest, runs sorted by id, what it left out."""

    path: Path
    name: str
    definition_sha256: str
    mode: str
    duration_s: float
    runs: tuple[SuiteRun, ...]
    unavailable: tuple[Unavailable, ...]
    files: dict[str, FileEntry]
    document: dict[str, Any]

    def __iter__(self) -> Iterator[SuiteRun]:
        return iter(self.runs)

    def __len__(self) -> int:
        return len(self.runs)

    @property
    def attacks(self) -> tuple[str, ...]:
        """The attack types present (with 'benign'), sorted."""
        return tuple(sorted({r.attack for r in self.runs}))

    def run(self, run_id: str) -> SuiteRun:
        """The run of that id (SuiteError naming it and the suite if there is none)."""
        for r in self.runs:
            if r.run_id == run_id:
                return r
        raise SuiteError(f'{self.path / SUITE_MANIFEST}: no run {run_id!r}')

    def select(self, *, attack: str | None = None, preset: str | None = None,
               weather: str | None = None, seed: int | None = None) -> tuple[SuiteRun, ...]:
        """The runs matching every given field, in run-id order."""
        return tuple(r for r in self.runs
                     if (attack is None or r.attack == attack)
                     and (preset is None or r.preset == preset)
                     and (weather is None or r.weather == weather)
                     and (seed is None or r.seed == seed))


def _read_table(path: Path, columns: tuple[str, ...]) -> dict[str, list[Any]]:
    import pyarrow as pa
    import pyarrow.parquet as pq
    try:
        table = pq.read_table(path, columns=list(columns))
    except FileNotFoundError as err:
        raise SuiteError(f'{path}: missing') from err
    except (OSError, pa.ArrowException, KeyError) as err:
        raise SuiteError(f'{path}: cannot read: {" ".join(str(err).split())}') from err
    return {c: table.column(c).to_pylist() for c in columns}


class _Fields:
    """Typed access to one JSON object; errors name the manifest and the key path."""

    def __init__(self, doc: Any, where: str, source: Path) -> None:
        if not isinstance(doc, dict):
            raise SuiteError(f'{source}: {where or "top level"}: must be an object')
        self.doc, self.where, self.source = doc, where, source

    def _get(self, key: str) -> Any:
        if key not in self.doc:
            raise SuiteError(f'{self.source}: {self._at(key)}: missing')
        return self.doc[key]

    def _at(self, key: str) -> str:
        return f'{self.where}.{key}' if self.where else key

    def _bad(self, key: str, what: str) -> SuiteError:
        return SuiteError(f'{self.source}: {self._at(key)}: must be {what}, got '
                          f'{self.doc.get(key)!r}')

    def text(self, key: str) -> str:
        value = self._get(key)
        if not isinstance(value, str):
            raise self._bad(key, 'a string')
        return value

    def integer(self, key: str, minimum: int = 0) -> int:
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self._bad(key, f'an integer >= {minimum}')
        return value

    def number(self, key: str) -> float:
        value = self._get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
                value):
            raise self._bad(key, 'a finite number')
        return float(value)

    def digest(self, key: str) -> str:
        value = self.text(key)
        if len(value) != 64 or any(c not in '0123456789abcdef' for c in value):
            raise self._bad(key, 'a SHA-256 in lower-case hex')
        return value

    def items(self, key: str) -> list[Any]:
        value = self._get(key)
        if not isinstance(value, list):
            raise self._bad(key, 'a list')
        return value

    def sub(self, key: str) -> _Fields:
        return _Fields(self._get(key), self._at(key), self.source)

    def element(self, key: str, index: int, value: Any) -> _Fields:
        return _Fields(value, f'{self._at(key)}[{index}]', self.source)


def _files(fields: _Fields, key: str) -> dict[str, FileEntry]:
    entries = fields.sub(key)
    out = {}
    for name in sorted(entries.doc):
        entry = entries.sub(name)
        if Path(name).is_absolute() or '..' in Path(name).parts:
            raise SuiteError(f'{fields.source}: {entries._at(name)}: must be a relative path '
                             'inside the suite')
        out[name] = FileEntry(entry.integer('bytes'), entry.digest('sha256'))
    return out


def _texts(fields: _Fields, key: str) -> list[str]:
    values = fields.items(key)
    if not all(isinstance(v, str) for v in values):
        raise fields._bad(key, 'a list of strings')
    return values


def _run(suite_dir: Path, fields: _Fields) -> SuiteRun:
    run_id = fields.text('run_id')
    if not run_id or '/' in run_id or run_id.startswith('.'):
        raise fields._bad('run_id', 'a plain folder name')
    windows = []
    for i, raw in enumerate(fields.items('windows')):
        w = fields.element('windows', i, raw)
        windows.append(AttackWindow(w.text('attack'), w.integer('onset_ns'),
                                    w.integer('end_ns'), w.text('suspended_ecu')))
    return SuiteRun(suite_dir, run_id, fields.text('preset'), fields.text('vehicle'),
                    fields.text('attack'), fields.text('variant'), fields.text('weather'),
                    fields.number('rain_mm_h'), fields.integer('seed'),
                    fields.integer('ticks', 1), fields.integer('tick_period_ns', 1),
                    tuple(_texts(fields, 'clients')),
                    fields.digest('scenario_sha256'), fields.digest('recording_sha256'),
                    fields.integer('frames'), fields.integer('positives'), tuple(windows),
                    _files(fields, 'files'))


def read_suite_document(path: str | Path) -> dict[str, Any]:
    """The parsed suite.json of a suite folder, its format and its own digest checked."""
    suite_dir = Path(path)
    source = suite_dir / SUITE_MANIFEST
    try:
        doc = json.loads(source.read_text(encoding='utf-8'))
    except FileNotFoundError as err:
        raise SuiteError(f'{suite_dir}: not a suite folder (no {SUITE_MANIFEST})') from err
    except (OSError, UnicodeDecodeError) as err:
        raise SuiteError(f'{source}: cannot read: {err}') from err
    except json.JSONDecodeError as err:
        raise SuiteError(f'{source}: invalid JSON: {err}') from err
    fields = _Fields(doc, '', source)
    if fields.text('format') != FORMAT:
        raise fields._bad('format', repr(FORMAT))
    if fields.integer('format_version') != FORMAT_VERSION:
        raise SuiteError(f'{source}: format_version: {doc["format_version"]} is not supported '
                         f'(this reader reads version {FORMAT_VERSION})')
    if fields.digest('suite_sha256') != document_sha256(doc):
        raise SuiteError(f'{source}: suite_sha256 does not match the manifest\'s content '
                         '(edited by hand?)')
    return doc


def load_suite(path: str | Path) -> Suite:
    """Load a suite folder's manifest (SuiteError naming file and key on anything wrong)."""
    suite_dir = Path(path)
    doc = read_suite_document(suite_dir)
    fields = _Fields(doc, '', suite_dir / SUITE_MANIFEST)
    runs = tuple(_run(suite_dir, fields.element('runs', i, raw))
                 for i, raw in enumerate(fields.items('runs')))
    ids = [r.run_id for r in runs]
    if ids != sorted(set(ids)):
        raise SuiteError(f'{fields.source}: runs: run ids must be unique and sorted')
    unavailable = []
    for i, raw in enumerate(fields.items('unavailable')):
        u = fields.element('unavailable', i, raw)
        unavailable.append(Unavailable(u.text('preset'), u.text('attack'), u.text('reason')))
    return Suite(suite_dir, fields.text('suite'), fields.digest('definition_sha256'),
                 fields.text('mode'), fields.number('duration_s'), runs, tuple(unavailable),
                 _files(fields, 'files'), doc)


def check_files(suite_dir: Path, entries: dict[str, FileEntry], prefix: str = '') -> str | None:
    """The first file (sorted) whose size or SHA-256 differs from its entry, as one line."""
    for name, entry in sorted(entries.items()):
        target = suite_dir / prefix / name
        shown = f'{prefix}/{name}' if prefix else name
        if not target.is_file():
            return f'{shown}: missing'
        size = target.stat().st_size
        if size != entry.bytes:
            return f'{shown}: {size} bytes, the manifest says {entry.bytes}'
        digest = file_sha256(target)
        if digest != entry.sha256:
            return f'{shown}: sha256 {digest[:16]}... differs from the manifest\'s ' \
                   f'{entry.sha256[:16]}...'
    return None
