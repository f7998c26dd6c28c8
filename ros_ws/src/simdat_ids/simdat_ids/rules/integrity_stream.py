"""Integrity frame by frame (the streaming path of ``integrity.check``): each ``integrity:``
entry's checksum (computed by ``integrity.expected_checksum`` itself) and its counter against
the previous frame of the same id.
"""

from __future__ import annotations

import numpy as np

from simdat_ids.detection.alerts import RULE_INTEGRITY, SEVERITY_HIGH
from simdat_ids.detection.profile import IntegrityCheck, Profile
from simdat_ids.rules.frame_view import FrameView, ScalarSignal
from simdat_ids.rules.integrity import expected_checksum
from simdat_ids.rules.periodicity_stream import AlertRow


class _Entry:
    __slots__ = ('check', 'checksum', 'counter', 'checksum_detail', 'counter_detail')

    def __init__(self, check: IntegrityCheck) -> None:
        self.check = check
        self.checksum = None
        if check.checksum is not None and check.checksum_spec is not None:
            self.checksum = ScalarSignal(check.checksum_spec.name, check.checksum_spec)
        self.counter = None
        if check.counter_spec is not None and check.counter_modulo > 1:
            self.counter = ScalarSignal(check.counter_spec.name, check.counter_spec)
        self.checksum_detail = f'{check.message} checksum ({check.checksum}) mismatch [raw]'
        self.counter_detail = f'{check.message} counter did not advance by one [raw]'


class IntegrityStream:
    """Checksums and counters per frame of the profile's ``integrity:`` entries."""

    def __init__(self, profile: Profile) -> None:
        self._by_key: dict[int, list[_Entry]] = {}
        for check in profile.integrity:
            self._by_key.setdefault(check.frame_key, []).append(_Entry(check))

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
                got = entry.checksum.raw(f.word_le, f.word_be)
                data = np.frombuffer(f.data, np.uint8).reshape(1, 8)
                want = int(expected_checksum(chk, data, np.array([f.dlc], np.int64))[0])
                if got != want:
                    out.append((f.row, RULE_INTEGRITY, entry.checksum_detail, float(got),
                                float(want), SEVERITY_HIGH))
            prev = f.prev
            if entry.counter is not None and prev is not None and prev.dlc >= chk.length:
                counter = entry.counter.raw(f.word_le, f.word_be)
                expected = (entry.counter.raw(prev.word_le, prev.word_be) + 1) % \
                    chk.counter_modulo
                if counter != expected:
                    out.append((f.row, RULE_INTEGRITY, entry.counter_detail, float(counter),
                                float(expected), SEVERITY_HIGH))
