"""The per-frame checksums (rules/integrity_stream.frame_checksum) equal the vectorised ones
(rules/integrity.expected_checksum) on random payloads of every DLC, for every kind, with
standard and extended ids."""

from __future__ import annotations

import numpy as np
import pytest

from simdat_ids.detection.frames import EXTENDED_KEY_BIT
from simdat_ids.detection.profile import IntegrityCheck
from simdat_ids.detection.signals import SignalSpec
from simdat_ids.rules.integrity import expected_checksum
from simdat_ids.rules.integrity_stream import frame_checksum


def _check(kind: str, key: int) -> IntegrityCheck:
    spec = SignalSpec('CHECKSUM', key, 56 if kind == 'autosar_e2e_p1' else 63, 8, False,
                      False, 1.0, 0.0, None, None, '')
    return IntegrityCheck('MSG', key, 8, kind, spec, None, 0, 0x1A2B)


@pytest.mark.parametrize('kind', ['toyota', 'honda', 'autosar_e2e_p1'])
@pytest.mark.parametrize('key', [0x0B4, 0x7FF, 0x1ABCDEF | EXTENDED_KEY_BIT])
def test_frame_checksum_equals_vectorised(kind: str, key: int) -> None:
    rng = np.random.Generator(np.random.PCG64(5))
    n = 400
    dlc = rng.integers(0, 9, n)
    data = rng.integers(0, 256, (n, 8)).astype(np.uint8)
    data[np.arange(8)[None, :] >= dlc[:, None]] = 0  # a FrameBatch zeroes beyond the DLC
    check = _check(kind, key)
    want = expected_checksum(check, data, dlc.astype(np.int64)).tolist()
    got = [frame_checksum(check, bytes(row), int(d)) for row, d in zip(data, dlc, strict=True)]
    assert got == want
    assert len(set(got)) > 4  # the payloads are varied enough to tell kinds apart
