"""CRC-8 SAE J1850 and an AUTOSAR E2E profile 1 style frame CRC (DBC CM_ comments)."""

from __future__ import annotations

POLY = 0x1D
INIT = 0xFF
XOR_OUT = 0xFF


def _table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_TABLE = _table()


def crc8_sae_j1850(data: bytes, init: int = INIT, xor_out: int = XOR_OUT) -> int:
    """CRC-8/SAE-J1850 (poly 0x1D, init 0xFF, xorout 0xFF; check('123456789') = 0x4B)."""
    crc = init
    for byte in data:
        crc = _TABLE[crc ^ byte]
    return crc ^ xor_out


def e2e_crc(data_id: int, payload: bytes) -> int:
    """CRC over the 16-bit data id (low byte first) and the protected payload bytes."""
    return crc8_sae_j1850(bytes((data_id & 0xFF, (data_id >> 8) & 0xFF)) + payload)
