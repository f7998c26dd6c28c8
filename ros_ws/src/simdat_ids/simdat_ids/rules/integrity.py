"""Checksum and counter checks per message (profile ``integrity:``), vectorised.

Kinds of checksum (the algorithms opendbc's packers use, re-implemented over numpy arrays):

- ``toyota``: (DLC + the bytes of the frame id + every payload byte but the last) mod 256 in
  the last byte (opendbc ``toyota_checksum``).
- ``honda``: 4-bit; 8 - (sum of the id's nibbles + every payload nibble except the checksum
  nibble, the low nibble of the last byte), +3 for a 29-bit id, mod 16 (opendbc
  ``honda_checksum``); with its 2-bit COUNTER.
- ``autosar_e2e_p1``: CRC-8/SAE-J1850 over the data ID (low byte, high byte) and the bytes
  before the CRC byte (AUTOSAR E2E profile 1, the simulator's ``can/e2e.py``); counter mod 15.

A counter must advance by one (mod its modulo) from the previous frame of the same id. The
alerts have their own rule id (``RULE_INTEGRITY``), detail naming the check, so a checksum
failure is told apart from a value out of its learned range.

Training arms each check (``calibrate``): a checksum or counter that fails on more than 1 %
of the benign training frames of its message does not hold on this car (another algorithm, a
counter in another place, a logger that drops frames), so it is disarmed with a warning instead
of alarming on every frame of that id. A check whose message the training frames lack stays
armed: the profile's word is all there is.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.alerts import (
    RULE_INTEGRITY,
    SEVERITY_HIGH,
    AlertBuilder,
    AlertColumns,
)
from simdat_ids.detection.frames import EXTENDED_KEY_BIT
from simdat_ids.detection.profile import IntegrityCheck, Profile, ProfileWarning
from simdat_ids.detection.signals import decode_raw
from simdat_ids.rules.features import Features
from simdat_vehicle.can.e2e import crc8_sae_j1850


def _crc_table() -> np.ndarray:
    return np.array([crc8_sae_j1850(bytes([b]), 0) for b in range(256)], np.uint8)


_CRC_TABLE = _crc_table()


def expected_checksum(check: IntegrityCheck, data: np.ndarray, dlc: np.ndarray) -> np.ndarray:
    """The checksum each row (M, 8) should carry under ``check.checksum``."""
    frame_id = check.frame_key & ~EXTENDED_KEY_BIT
    n = data.shape[0]
    cols = np.arange(8)[None, :]
    d = data.astype(np.int64)
    if check.checksum == 'toyota':
        addr = 0
        a = frame_id
        while a:
            addr += a & 0xFF
            a >>= 8
        body = np.where(cols < (dlc[:, None] - 1), d, 0).sum(axis=1)
        return (dlc.astype(np.int64) + addr + body) & 0xFF
    if check.checksum == 'honda':
        addr = 0
        a = frame_id
        while a:
            addr += a & 0xF
            a >>= 4
        last = cols == (dlc[:, None] - 1)
        nib = np.where(last, d >> 4, (d & 0xF) + (d >> 4))
        s = 8 - (addr + np.where(cols < dlc[:, None], nib, 0).sum(axis=1))
        if check.frame_key & EXTENDED_KEY_BIT:
            s += 3
        return s & 0xF
    if check.checksum == 'autosar_e2e_p1':
        assert check.checksum_spec is not None
        crc_byte = check.checksum_spec.start_bit // 8
        crc = np.full(n, 0xFF, np.uint8)
        for b in (check.data_id & 0xFF, (check.data_id >> 8) & 0xFF):
            crc = _CRC_TABLE[crc ^ np.uint8(b)]
        for k in range(crc_byte):
            crc = _CRC_TABLE[crc ^ data[:, k]]
        return (crc ^ 0xFF).astype(np.int64)
    raise ValueError(f'unknown checksum kind {check.checksum!r}')


ARM_FRACTION = 0.99
"""A check runs when at least this share of its message's benign training frames pass."""


@dataclass(frozen=True)
class IntegrityModel:
    """Per check of the profile's ``integrity:`` entries, in their order ('MSG checksum',
    'MSG counter'): benign training frames judged, failures, and whether the check runs."""

    names: tuple[str, ...] = ()
    frames: tuple[int, ...] = ()
    failures: tuple[int, ...] = ()
    armed: tuple[bool, ...] = ()

    def runs(self, name: str) -> bool:
        """Whether the check ``name`` runs (a check the model does not know does)."""
        return dict(zip(self.names, self.armed, strict=True)).get(name, True)


def checksum_name(chk: IntegrityCheck) -> str:
    """The name of an entry's checksum check in the model."""
    return f'{chk.message} checksum'


def counter_name(chk: IntegrityCheck) -> str:
    """The name of an entry's counter check in the model."""
    return f'{chk.message} counter'


def _judged(feat: Features, chk: IntegrityCheck
            ) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """(check name, rows judged, got, want, bad) of the checksum and the counter of one entry
    (those it declares)."""
    batch = feat.batch
    rows = np.nonzero((feat.key == chk.frame_key) & (batch.dlc >= chk.length))[0]
    data = batch.data[rows]
    out = []
    if chk.checksum is not None and chk.checksum_spec is not None:
        got = decode_raw(data, chk.checksum_spec)
        want = expected_checksum(chk, data, batch.dlc[rows].astype(np.int64))
        out.append((checksum_name(chk), rows, got, want, got != want))
    if chk.counter_spec is not None and chk.counter_modulo > 1:
        counter = decode_raw(data, chk.counter_spec)
        prev = feat.prev[rows]   # no rows: every array below is empty
        pos = np.minimum(np.searchsorted(rows, prev), rows.shape[0] - 1)
        has = (prev >= 0) & (rows[pos] == prev)
        expected = (counter[pos] + 1) % chk.counter_modulo
        out.append((counter_name(chk), rows[has], counter[has], expected[has],
                    (counter != expected)[has]))
    return out


def calibrate(feat: Features, profile: Profile) -> IntegrityModel | None:
    """Arm every check on benign frames (None without ``integrity:`` entries); a disarmed one
    is a ``ProfileWarning`` naming it and its failure count."""
    if not profile.integrity:
        return None
    names, frames, failures, armed = [], [], [], []
    for chk in profile.integrity:
        for name, rows, _got, _want, bad in _judged(feat, chk):
            n, k = int(rows.shape[0]), int(np.count_nonzero(bad))
            on = n == 0 or n - k >= ARM_FRACTION * n
            names.append(name)
            frames.append(n)
            failures.append(k)
            armed.append(on)
            if not on:
                warnings.warn(f'{profile.name}: integrity check {name} fails on {k} of {n} '
                              'benign training frames: it does not hold on this car, so it is '
                              'disarmed (check the profile)', ProfileWarning, stacklevel=2)
    return IntegrityModel(tuple(names), tuple(frames), tuple(failures), tuple(armed))


def check(feat: Features, profile: Profile, model: IntegrityModel | None = None
          ) -> AlertColumns:
    """Checksum and counter alerts of every ``integrity:`` entry of the profile that the model
    arms (every one without a model)."""
    out = AlertBuilder(RULE_INTEGRITY)
    for chk in profile.integrity:
        for name, rows, got, want, bad in _judged(feat, chk):
            if rows.shape[0] == 0 or (model is not None and not model.runs(name)):
                continue
            what = (f'checksum ({chk.checksum}) mismatch' if name == checksum_name(chk)
                    else 'counter did not advance by one')
            out.add(rows[bad], got[bad].astype(float), want[bad].astype(float), SEVERITY_HIGH,
                    f'{chk.message} {what} [raw]')
    return out.build()
