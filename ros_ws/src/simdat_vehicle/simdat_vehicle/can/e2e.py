"""End-to-end protection of safety-relevant frames, AUTOSAR E2E profile 1 style.

CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF; check value 0x4B over b'123456789')
computed over the data ID (low byte, then high byte) and the payload bytes before the CRC byte,
plus a 4-bit alive counter that runs 0..14 (15 is invalid in profile 1).
"""

from __future__ import annotations

import functools

COUNTER_MODULO = 15


def _make_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_TABLE = _make_table()
CRC_TABLE = _TABLE
"""CRC-8/SAE-J1850 table: crc = CRC_TABLE[crc ^ byte] per byte."""


def crc8_sae_j1850(data: bytes, start: int = 0xFF) -> int:
    """CRC-8/SAE-J1850 without the final XOR applied by ``e2e_crc``."""
    crc = start
    for byte in data:
        crc = _TABLE[crc ^ byte]
    return crc


@functools.lru_cache(maxsize=256)
def e2e_start_state(data_id: int) -> int:
    """The CRC register after the data ID's two bytes (the CRC runs byte by byte, so the rest
    of the frame continues from it: one table pass over the payload per frame)."""
    return crc8_sae_j1850(bytes((data_id & 0xFF, (data_id >> 8) & 0xFF)))


def e2e_crc(data_id: int, payload: bytes) -> int:
    """Profile-1 style CRC over the 16-bit data ID and the protected payload bytes."""
    crc = e2e_start_state(data_id)
    for byte in payload:
        crc = _TABLE[crc ^ byte]
    return crc ^ 0xFF


def next_counter(counter: int) -> int:
    """The alive counter that follows counter (wraps at COUNTER_MODULO)."""
    return (counter + 1) % COUNTER_MODULO
