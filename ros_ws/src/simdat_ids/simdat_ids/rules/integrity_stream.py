"""Integrity frame by frame (the streaming path of ``integrity.check``): each ``integrity:``
entry's checksum (``frame_checksum``, the scalar twin of ``integrity.expected_checksum``,
tested equal on random payloads) and its counter against the previous frame of the same id.
"""

from __future__ import annotations

from simdat_ids.detection.alerts import RULE_INTEGRITY, SEVERITY_HIGH
from simdat_ids.detection.frames import EXTENDED_KEY_BIT
from simdat_ids.detection.profile import IntegrityCheck, Profile
from simdat_ids.rules.frame_view import FrameView, ScalarSignal
from simdat_ids.rules.integrity import IntegrityModel, checksum_name, counter_name
from simdat_ids.rules.periodicity_stream import AlertRow
from simdat_vehicle.can.e2e import crc8_sae_j1850


def _digit_sum(value: int, bits: int) -> int:
    total, mask = 0, (1 << bits) - 1
    while value:
        total += value & mask
        value >>= bits
    return total


def frame_checksum(check: IntegrityCheck, data: bytes, dlc: int) -> int:
    """The checksum one payload (8 bytes, zero beyond ``dlc``) should carry under
    ``check.checksum`` (kinds as in the integrity module doc)."""
    frame_id = check.frame_key & ~EXTENDED_KEY_BIT
    if check.checksum == 'toyota':
        return (dlc + _digit_sum(frame_id, 8) + sum(data[:max(dlc - 1, 0)])) & 0xFF
    if check.checksum == 'honda':
        total = 0
        for k in range(min(dlc, 8)):
            b = data[k]
            total += b >> 4 if k == dlc - 1 else (b & 0xF) + (b >> 4)
        s = 8 - (_digit_sum(frame_id, 4) + total)
        if check.frame_key & EXTENDED_KEY_BIT:
            s += 3
        return s & 0xF
    if check.checksum == 'autosar_e2e_p1':
        assert check.checksum_spec is not None
        crc_byte = check.checksum_spec.start_bit // 8
        head = bytes((check.data_id & 0xFF, (check.data_id >> 8) & 0xFF))
        return crc8_sae_j1850(head + data[:crc_byte], 0xFF) ^ 0xFF
    raise ValueError(f'unknown checksum kind {check.checksum!r}')


class _Entry:
    __slots__ = ('check', 'checksum', 'counter', 'checksum_detail', 'counter_detail')

    def __init__(self, check: IntegrityCheck, model: IntegrityModel | None) -> None:
        self.check = check
        self.checksum = None
        if (check.checksum is not None and check.checksum_spec is not None
                and (model is None or model.runs(checksum_name(check)))):
            self.checksum = ScalarSignal(check.checksum_spec.name, check.checksum_spec)
        self.counter = None
        if (check.counter_spec is not None and check.counter_modulo > 1
                and (model is None or model.runs(counter_name(check)))):
            self.counter = ScalarSignal(check.counter_spec.name, check.counter_spec)
        self.checksum_detail = f'{check.message} checksum ({check.checksum}) mismatch [raw]'
        self.counter_detail = f'{check.message} counter did not advance by one [raw]'


class IntegrityStream:
    """Checksums and counters per frame of the profile's ``integrity:`` entries that the model
    arms (every one without a model)."""

    def __init__(self, profile: Profile, model: IntegrityModel | None = None) -> None:
        self._by_key: dict[int, list[_Entry]] = {}
        for check in profile.integrity:
            self._by_key.setdefault(check.frame_key, []).append(_Entry(check, model))

    @property
    def keys(self) -> frozenset[int]:
        """Id keys with an integrity entry."""
        return frozenset(self._by_key)

    def frame(self, f: FrameView, out: list[AlertRow]) -> None:
        """The alerts of frame ``f``."""
        for entry in self._by_key.get(f.key, ()):
            chk = entry.check
            if f.dlc < chk.length:
                continue
            if entry.checksum is not None:
                got = entry.checksum.raw(f)
                want = frame_checksum(chk, f.data, f.dlc)
                if got != want:
                    out.append((f.row, RULE_INTEGRITY, entry.checksum_detail, float(got),
                                float(want), SEVERITY_HIGH))
            prev = f.prev
            if entry.counter is not None and prev is not None and prev.dlc >= chk.length:
                counter = entry.counter.raw(f)
                expected = (entry.counter.raw(prev) + 1) % \
                    chk.counter_modulo
                if counter != expected:
                    out.append((f.row, RULE_INTEGRITY, entry.counter_detail, float(counter),
                                float(expected), SEVERITY_HIGH))
