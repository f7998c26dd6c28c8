"""Read a simulated run folder back: delivered frames with their ground truth, IDS alerts and
attacker states (rosbag2/recording_0.mcap + manifest.json, as written by ``simdat run``)."""

from __future__ import annotations

import hashlib
import json
import sys
from array import array
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from simdat_ids.attacks.attacker_client import AttackState
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_state import IdsAlert
from simdat_ids.errors import RunFileError

FRAMES_TOPIC = '/simdat/can/frames'
IDS_TOPIC = '/simdat/ids/state'
ATTACKER_TOPIC = '/simdat/attacker/state'
_TOPICS = (FRAMES_TOPIC, IDS_TOPIC, ATTACKER_TOPIC)


@dataclass(frozen=True, eq=False)
class SimRun:
    """One run: frames in bus order with ``sender`` (ground truth) and ``tick`` per frame."""

    path: Path
    seed: int
    tick_period_ns: int
    ticks: int
    scenario_name: str
    clients: tuple[str, ...]
    frames: FrameBatch
    sender: np.ndarray  # str per frame (ground truth: never shown to the IDS)
    frame_tick: np.ndarray  # tick in which the frame was queued
    ids_states: tuple[tuple[int, int, tuple[IdsAlert, ...]], ...]  # (tick, checked, alerts)
    attack_states: tuple[AttackState, ...]
    mcap_sha256: str

    @property
    def has_ids(self) -> bool:
        """Whether the run had an IDS client."""
        return 'ids' in self.clients

    @property
    def alerts(self) -> tuple[IdsAlert, ...]:
        """Every recorded IDS alert of the run."""
        return tuple(a for _, _, alerts in self.ids_states for a in alerts)


def _manifest(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads((path / 'manifest.json').read_text())
    except OSError as err:
        raise RunFileError(f'{path}: not a run folder (manifest.json: {err.strerror})') from err
    except json.JSONDecodeError as err:
        raise RunFileError(f'{path / "manifest.json"}: invalid JSON: {err}') from err
    if not isinstance(doc, dict):
        raise RunFileError(f'{path / "manifest.json"}: top level must be a mapping')
    return doc


def _scenario_name(doc: dict[str, Any]) -> str:
    import yaml

    try:
        scenario = yaml.safe_load(str(doc.get('scenario', ''))) or {}
    except yaml.YAMLError:
        scenario = {}
    name = scenario.get('name') if isinstance(scenario, dict) else None
    return str(name or doc.get('scenario_file', ''))


@dataclass(frozen=True)
class RunHeader:
    """A run folder's manifest figures and its recordings."""

    path: Path
    seed: int
    tick_period_ns: int
    ticks: int
    clients: tuple[str, ...]
    scenario_name: str
    mcaps: tuple[Path, ...]


def read_header(path: str | Path) -> RunHeader:
    """The manifest's figures and the rosbag2 recordings of a run folder (RunFileError naming
    the file if it is not one)."""
    path = Path(path)
    doc = _manifest(path)
    try:
        seed = int(doc['seed'])
        period = int(doc['tick_period_ns'])
        ticks = int(doc.get('ticks', 0))
        clients = tuple(str(c) for c in doc.get('clients', ()))
    except (KeyError, TypeError, ValueError) as err:
        raise RunFileError(f'{path / "manifest.json"}: missing or invalid key: {err}') from err
    mcaps = tuple(sorted((path / 'rosbag2').glob('*.mcap')))
    if not mcaps:
        raise RunFileError(f'{path}: no rosbag2/*.mcap recording')
    return RunHeader(path, seed, period, ticks, clients, _scenario_name(doc), mcaps)


def messages(mcaps: tuple[Path, ...], topics: tuple[str, ...]) -> Iterator[tuple[str, Any]]:
    """(topic, deserialised message) of the given topics, recording after recording, streamed
    (a 30-min bag is ~200 MB); RunFileError naming the file if one cannot be read."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    from simdat_vehicle.protocol.cdr_codec import shared_catalog

    catalog = shared_catalog()
    for mcap_path in mcaps:
        try:
            stream = mcap_path.open('rb')
        except OSError as err:
            raise RunFileError(f'{mcap_path}: cannot read the recording: {err}') from err
        try:
            reader = make_reader(stream)
            for schema, channel, message in reader.iter_messages(topics=list(topics)):
                assert schema is not None  # rosbag2 MCAP: every channel has a schema
                yield channel.topic, catalog.deserialize(message.data, schema.name)
        except (McapError, KeyError, ValueError, EOFError) as err:
            raise RunFileError(f'{mcap_path}: cannot read the recording: {err}') from err
        finally:
            stream.close()


def read_run(path: str | Path) -> SimRun:
    """A run folder read back (RunFileError naming the file if it is not one)."""
    header = read_header(path)
    # Typed columns, not lists of Python objects: a 30-min run has ~900 000 frames.
    times = array('q')
    ids = array('I')
    ext = array('B')
    dlcs = array('B')
    payloads = bytearray()   # 8 bytes per frame, zero beyond the DLC (FrameBatch's layout)
    senders: list[str] = []
    frame_ticks = array('q')
    ids_states: list[tuple[int, int, tuple[IdsAlert, ...]]] = []
    attack_states: list[AttackState] = []
    digest = hashlib.sha256()
    for mcap_path in header.mcaps:
        # Streamed, never read whole: a 30-min bag is ~200 MB (the RSS jump at a long run's
        # end, issue 14); the digest is taken over the same bytes in 1 MiB blocks.
        try:
            with mcap_path.open('rb') as whole:
                while block := whole.read(1 << 20):
                    digest.update(block)
        except OSError as err:
            raise RunFileError(f'{mcap_path}: cannot read the recording: {err}') from err
    try:
        for topic, msg in messages(header.mcaps, _TOPICS):
            if topic == FRAMES_TOPIC:
                times.append(int(msg.bus_time_ns))
                ids.append(int(msg.arbitration_id))
                ext.append(bool(msg.is_extended_id))
                data = np.asarray(msg.data, np.uint8).tobytes()
                if len(data) > 8:
                    raise ValueError(f'a CAN frame with {len(data)} data bytes (> 8)')
                dlcs.append(len(data))
                payloads += data.ljust(8, b'\0')
                senders.append(sys.intern(str(msg.sender)))  # a handful of ECUs
                frame_ticks.append(int(msg.tick))
            elif topic == IDS_TOPIC:
                alerts = tuple(
                    IdsAlert(int(a.tick), int(a.bus_time_ns), int(a.rule),
                             int(a.arbitration_id), float(a.residual), float(a.threshold),
                             int(a.severity), str(a.detail))
                    for a in msg.alerts)
                ids_states.append((int(msg.tick), int(msg.frames_checked), alerts))
            else:
                attack_states.append(AttackState(int(msg.tick), int(msg.attack),
                                                 bool(msg.active), int(msg.frames_injected),
                                                 str(msg.suspended_ecu)))
    except ValueError as err:
        raise RunFileError(f'{header.mcaps[-1]}: cannot read the recording: {err}') from err
    # The columns as they are (views of the typed buffers, no copies: issue 14's end-of-run
    # peak); FrameBatch's own layout: int64 times, uint32 ids, uint8 DLCs, n x 8 payloads.
    frames = FrameBatch(
        np.frombuffer(times, np.int64), np.frombuffer(ids, np.uint32),
        np.frombuffer(dlcs, np.uint8), np.frombuffer(payloads, np.uint8).reshape(-1, 8),
        np.frombuffer(ext, np.uint8).view(bool))
    return SimRun(header.path, header.seed, header.tick_period_ns, header.ticks,
                  header.scenario_name, header.clients, frames,
                  np.array(senders, dtype=object), np.frombuffer(frame_ticks, np.int64),
                  tuple(ids_states), tuple(attack_states), digest.hexdigest())
