"""The run's Parquet tables: what each holds, its column types and units, and its rows.

Ground truth (world, actors, frame senders, attack labels) and perceived or observed data
(sensor output, CAN traffic, ECU states, IDS alerts) live in separate tables, so a detector
trained on ``can_frames`` cannot see ``frame_labels.sender``. Every row carries ``tick`` and a
simulated time in ns. Rows are taken by attribute name, so core dataclasses (recording) and
deserialised messages (recovery) fill the same rows.

Types: float64 wherever the message field is float64, except the sensor tables (``perceived``,
``perceived_radar_targets``), which are float32 as the paper's data products specify: each value
is the float64 of the bag rounded to nearest float32 (the bag stays the exact record).
"""

from __future__ import annotations

from operator import attrgetter
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import pyarrow as pa

from simdat_supervisor.recording.parquet_writer import Column, ParquetTable, TableSpec

PARQUET_FOLDER = 'parquet'
U64, I64, U32, I32, U8 = pa.uint64(), pa.int64(), pa.uint32(), pa.int32(), pa.uint8()
F64, F32, BOOL, STR, BIN = pa.float64(), pa.float32(), pa.bool_(), pa.string(), pa.binary()


def _key(time_doc: str) -> tuple[Column, Column]:
    return (Column('tick', U64, '1', 'tick index k'),
            Column('time_ns', I64, 'ns', time_doc))


_TICK_KEY = _key('simulated time of the tick start, k * tick period')
_FRAME_KEY = (Column('frame_index', U64, '1', 'index of the frame in the run, in bus order'),
              Column('tick', U64, '1', 'tick whose bus window delivered the frame'),
              Column('bus_time_ns', I64, 'ns', 'simulated end-of-frame time on the bus'))

CAN_FRAMES = TableSpec('can_frames', 'observed', 'every frame delivered by the bus', _FRAME_KEY + (
    Column('queued_tick', U64, '1', 'tick in which the sender queued the frame'),
    Column('queued_time_ns', I64, 'ns', 'simulated time the frame was released'),
    Column('arbitration_id', U32, '', '11-bit or 29-bit CAN identifier'),
    Column('is_extended_id', BOOL, '1', 'true for a 29-bit identifier'),
    Column('dlc', U8, 'byte', 'data length code'),
    Column('data', BIN, '', 'payload, exactly dlc bytes'),
))
FRAME_LABELS = TableSpec('frame_labels', 'ground_truth', 'who really sent each frame',
                         _FRAME_KEY + (Column('sender', STR, '', 'sending ECU: ground truth'),))
_WORLD_F64 = (('ego_x_m', 'm'), ('ego_speed_mps', 'm/s'), ('ego_accel_mps2', 'm/s^2'),
              ('road_grade_rad', 'rad'))
_LEAD_F64 = (('lead_range_m', 'm'), ('lead_range_rate_mps', 'm/s'), ('rain_mm_h', 'mm/h'),
             ('fog_visibility_m', 'm'))
GROUND_TRUTH = TableSpec('ground_truth', 'ground_truth', 'scenario world state per tick',
                         _TICK_KEY
                         + tuple(Column(n, F64, u, n) for n, u in _WORLD_F64)
                         + (Column('lead_present', BOOL, '1', 'lead vehicle in the ego lane'),)
                         + tuple(Column(n, F64, u, n) for n, u in _LEAD_F64))
_ACTOR_F64 = (('x_m', 'm'), ('y_m', 'm'), ('speed_mps', 'm/s'), ('heading_rad', 'rad'),
              ('length_m', 'm'))
GROUND_TRUTH_ACTORS = TableSpec('ground_truth_actors', 'ground_truth', 'every actor per tick',
                                _TICK_KEY + (Column('actor_id', U32, '', '0 is the ego'),)
                                + tuple(Column(n, F64, u, n) for n, u in _ACTOR_F64)
                                + (Column('lane_index', I32, '', '0 = rightmost'),))
ATTACK_LABELS = TableSpec('attack_labels', 'ground_truth', 'attacker state per tick', _TICK_KEY + (
    Column('attack', U8, '', 'ATTACK_* constant of simdat_msgs/AttackState'),
    Column('active', BOOL, '1', 'attack window covers the tick'),
    Column('frames_injected', U32, '1', 'frames queued by the attacker'),
    Column('suspended_ecu', STR, '', 'ECU silenced by a suspension attack, or empty'),
))
_SENSOR_F32 = (('radar_detection_range_m', 'm'), ('radar_clutter_db', 'dB'),
               ('lidar_max_range_m', 'm'), ('ttc_s', 's'), ('aeb_decel_request_mps2', 'm/s^2'))
PERCEIVED = TableSpec('perceived', 'perceived', 'sensor ECU output per tick (float32)',
                      _TICK_KEY
                      + tuple(Column(n, F32, u, n) for n, u in _SENSOR_F32)
                      + (Column('lidar_return_count', U32, '1', 'LiDAR returns'),
                         Column('radar_target_count', U32, '1', 'radar detections')))
_TARGET_F32 = (('range_m', 'm'), ('range_rate_mps', 'm/s'), ('azimuth_rad', 'rad'),
               ('snr_db', 'dB'))
PERCEIVED_RADAR_TARGETS = TableSpec(
    'perceived_radar_targets', 'perceived', 'radar detections per tick (float32)',
    _TICK_KEY + (Column('target_index', U32, '', 'index in the tick\'s detection list'),)
    + tuple(Column(n, F32, u, n) for n, u in _TARGET_F32))
IDS_ALERTS = TableSpec('ids_alerts', 'observed', 'every IDS alert', _TICK_KEY + (
    Column('alert_index', U32, '', 'index in the tick\'s alert list'),
    Column('frame_tick', U64, '1', 'tick in which the offending frame was delivered'),
    Column('bus_time_ns', I64, 'ns', 'bus time of the offending frame'),
    Column('rule', U8, '', 'RULE_* constant of simdat_msgs/IdsAlert'),
    Column('arbitration_id', U32, '', 'CAN id of the offending frame'),
    Column('residual', F64, 'rule unit', 'test statistic'),
    Column('threshold', F64, 'rule unit', 'tolerance the residual exceeded'),
    Column('severity', U8, '', 'SEVERITY_* constant'),
    Column('detail', STR, '', 'human-readable reason'),
))
# ecu_states: one wide row per tick, a column group per ECU client present in the run.
ECU_FIELDS: dict[str, tuple[tuple[str, pa.DataType, str], ...]] = {
    'brake': (('decel_request_mps2', F64, 'm/s^2'), ('line_pressure_pa', F64, 'Pa'),
              ('brake_torque_nm', F64, 'N m'), ('decel_mps2', F64, 'm/s^2'),
              ('rejected_requests', U32, '1')),
    'bus': (('interconnect', U8, ''), ('frames', U32, '1'), ('bits', U64, 'bit'),
            ('load', F64, '1'), ('frames_sent', U32, '1'), ('frames_received', U32, '1')),
    'powertrain': (('engine_speed_radps', F64, 'rad/s'), ('engine_torque_nm', F64, 'N m'),
                   ('wheel_speed_radps', F64, 'rad/s'), ('throttle', F64, '1'),
                   ('converter_slip', F64, '1'), ('fuel_rate_kgps', F64, 'kg/s'),
                   ('gear', U8, ''), ('target_gear', U8, ''), ('shift_in_progress', BOOL, '1'),
                   ('demand_saturated', BOOL, '1')),
}


def ecu_states_spec(clients: Iterable[str]) -> TableSpec:
    """The ecu_states table for the clients of a run."""
    columns = [Column(f'{ecu}_{name}', kind, unit, f'{ecu} state {name}')
               for ecu in sorted(set(clients) & set(ECU_FIELDS))
               for name, kind, unit in ECU_FIELDS[ecu]]
    return TableSpec('ecu_states', 'observed', 'ECU internal states per tick',
                     _TICK_KEY + tuple(columns))


_WORLD_ROW = attrgetter(*(n for n, _ in _WORLD_F64), 'lead_present', *(n for n, _ in _LEAD_F64))
_ACTOR_ROW = attrgetter('id', *(n for n, _ in _ACTOR_F64), 'lane_index')
_SENSOR_ROW = attrgetter(*(n for n, _ in _SENSOR_F32), 'lidar_return_count')
_TARGET_ROW = attrgetter(*(n for n, _ in _TARGET_F32))


def _row_getter(names: list[str]) -> Callable[[Any], tuple[Any, ...]]:
    """attrgetter that always returns a tuple (attrgetter of one name returns the value)."""
    if len(names) == 1:
        return lambda obj: (getattr(obj, names[0]),)
    return attrgetter(*names)


class RunTables:
    """All Parquet tables of one run, fed tick by tick."""

    def __init__(self, run_dir: Path, clients: Iterable[str]) -> None:
        self.folder = run_dir / PARQUET_FOLDER
        self.folder.mkdir(parents=True, exist_ok=True)
        names = sorted(clients)
        specs = [CAN_FRAMES, FRAME_LABELS, GROUND_TRUTH, GROUND_TRUTH_ACTORS]
        self._ecus = [e for e in names if e in ECU_FIELDS]
        self._ecu_rows = [(e, _row_getter([n for n, _, _ in ECU_FIELDS[e]])) for e in self._ecus]
        if self._ecus:
            specs.append(ecu_states_spec(self._ecus))
        if 'sensor' in names:
            specs += [PERCEIVED, PERCEIVED_RADAR_TARGETS]
        if 'ids' in names:
            specs.append(IDS_ALERTS)
        if 'attacker' in names:
            specs.append(ATTACK_LABELS)
        self.tables = {s.name: ParquetTable(self.folder / f'{s.name}.parquet', s)
                       for s in specs}
        self._frame_index = 0

    def add_tick(self, tick: int, time_ns: int, world: Any, states: Mapping[str, Any],
                 frames: Iterable[Any]) -> None:
        """Append tick k's rows to every table: ground truth, perceived, ECU states, frames."""
        t = self.tables
        # attrgetter: one C call per row; pyarrow converts each value to the column's type.
        t['ground_truth'].append((tick, time_ns) + _WORLD_ROW(world))
        if world.actors:
            t['ground_truth_actors'].extend([(tick, time_ns) + _ACTOR_ROW(a)
                                             for a in world.actors])
        frames = frames if isinstance(frames, (tuple, list)) else tuple(frames)
        if frames:
            first = self._frame_index
            self._frame_index += len(frames)
            keys = [(first + k, tick, int(f.bus_time_ns)) for k, f in enumerate(frames)]
            payloads = [bytes(f.data) for f in frames]
            t['can_frames'].extend([
                key + (int(f.tick), int(f.queued_time_ns), int(f.arbitration_id),
                       bool(f.is_extended_id), len(data), data)
                for key, f, data in zip(keys, frames, payloads, strict=True)])
            t['frame_labels'].extend([key + (str(f.sender),)
                                      for key, f in zip(keys, frames, strict=True)])
        if self._ecus:
            row: tuple[Any, ...] = (tick, time_ns)
            for ecu, fields in self._ecu_rows:
                row += fields(states[ecu])
            t['ecu_states'].append(row)
        sensor = states.get('sensor')
        if sensor is not None and 'perceived' in t:
            targets = sensor.radar_targets
            t['perceived'].append((tick, time_ns) + _SENSOR_ROW(sensor) + (len(targets),))
            if targets:
                t['perceived_radar_targets'].extend([(tick, time_ns, i) + _TARGET_ROW(r)
                                                     for i, r in enumerate(targets)])
        ids = states.get('ids')
        if ids is not None and 'ids_alerts' in t:
            for i, a in enumerate(ids.alerts):
                t['ids_alerts'].append((tick, time_ns, i, int(a.tick), int(a.bus_time_ns),
                                        int(a.rule), int(a.arbitration_id), float(a.residual),
                                        float(a.threshold), int(a.severity), str(a.detail)))
        attacker = states.get('attacker')
        if attacker is not None and 'attack_labels' in t:
            t['attack_labels'].append((tick, time_ns, int(attacker.attack),
                                       bool(attacker.active), int(attacker.frames_injected),
                                       str(attacker.suspended_ecu)))

    def row_counts(self) -> dict[str, int]:
        """Rows written per table."""
        return {name: table.rows for name, table in sorted(self.tables.items())}

    def close(self) -> None:
        """Close every table, even after one failed; raise the first failure."""
        first: Exception | None = None
        for table in self.tables.values():
            try:
                table.close()
            except Exception as err:   # noqa: BLE001 - closed all, re-raised below
                first = first or err
        if first is not None:
            raise first
