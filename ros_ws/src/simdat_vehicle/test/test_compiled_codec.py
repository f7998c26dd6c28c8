"""The compiled DBC encoder and decoder give cantools' bytes and values: every message of the
shipped DBCs and of opendbc's Toyota DBCs, random values inside, on and outside each signal's
range, random payloads."""

from __future__ import annotations

import functools
import math
import struct
from importlib import resources
from pathlib import Path
from typing import Any, Callable

import cantools
import numpy as np
import pytest
from cantools.database.can import Database, Message

from simdat_vehicle.can.compiled_codec import compile_decoder, compile_encoder
from simdat_vehicle.can.database import CHECKSUM_TOYOTA, VehicleNetwork, toyota_checksum
from simdat_vehicle.can.e2e import e2e_crc
from simdat_vehicle.vehicle_params import PRESETS, load_preset

EXAMPLES = 200


def _opendbc_dbcs() -> list[Path]:
    try:
        import opendbc
    except ImportError:
        return []
    root = Path(opendbc.__file__).parent / 'dbc'
    return sorted(root.glob('toyota*.dbc')) + sorted(root.glob('generator/toyota/*.dbc'))


def _databases() -> list[tuple[str, Database]]:
    shipped = resources.files('simdat_vehicle').joinpath('dbc')
    out = []
    for name in ('simdat_vehicle.dbc', 'toyota_new_mc_pt.dbc'):
        out.append((name, cantools.database.load_string(
            shipped.joinpath(name).read_text(), 'dbc', strict=False)))
    for path in _opendbc_dbcs():
        try:
            loaded = cantools.database.load_file(str(path), strict=False)
        except cantools.database.UnsupportedDatabaseFormatError:
            continue   # toyota_iQ_2009_can.dbc: 29-bit ids cantools reads as 11-bit ones
        assert isinstance(loaded, Database)
        out.append((f'opendbc/{path.name}', loaded))
    return out


DATABASES = _databases()


def _raw_range(signal: Any) -> tuple[int, int]:
    if signal.is_signed:
        return -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    return 0, (1 << signal.length) - 1


def _value(signal: Any, rng: np.random.Generator) -> Any:
    """A physical value of one of several kinds; None = leave the signal out."""
    scale, offset = float(signal.scale), float(signal.offset)
    lo, hi = _raw_range(signal)
    kind = int(rng.integers(0, 10))
    if kind == 0:
        return None
    if kind == 1:
        return [math.nan, math.inf, -math.inf, 0, -0.0][int(rng.integers(0, 5))]
    if kind in (2, 3):    # exactly on a raw step, or half-way between two (rounding ties)
        k = int(rng.integers(lo, hi, endpoint=True)) if hi - lo < 2 ** 62 else int(
            rng.integers(-2 ** 31, 2 ** 31))
        return offset + (k + (0.5 if kind == 3 else 0.0)) * scale
    if kind == 4 and signal.minimum is not None:
        return signal.minimum - float(rng.exponential(1.0 + abs(signal.minimum)))
    if kind == 5 and signal.maximum is not None:
        return signal.maximum + float(rng.exponential(1.0 + abs(signal.maximum)))
    if kind == 6:
        return np.float64(offset + float(rng.uniform(lo, hi)) * scale)
    if kind == 7:
        return int(rng.integers(-1000, 1000))
    if kind == 8:         # past the raw width: cantools refuses, so must the compiled one
        return offset + (hi + 1 + float(rng.integers(0, 100))) * scale
    low = signal.minimum if signal.minimum is not None else offset + lo * scale
    high = signal.maximum if signal.maximum is not None else offset + hi * scale
    return float(rng.uniform(min(low, high), max(low, high)))


def _signals(message: Message, rng: np.random.Generator) -> dict[str, Any]:
    out = {}
    for signal in message.signals:
        value = _value(signal, rng)
        if value is not None:
            out[signal.name] = value
    return out


def _outcome(call: Callable[..., bytes], *args: Any) -> bytes | str:
    try:
        return call(*args)
    except Exception as err:  # noqa: BLE001 - the exception type is the outcome compared
        return type(err).__name__


def _reference_encode(network: VehicleNetwork, name: str, signals: dict[str, Any],
                      counter: int) -> bytes:
    """VehicleNetwork.encode as it was before the compiled encoder: cantools does it all."""
    spec = network.spec(name)
    message = network.database.get_message_by_name(name)
    values: dict[str, float] = {}
    for signal in message.signals:
        if signal.name == spec.counter_signal:
            values[signal.name] = counter
            continue
        value = float(signals.get(signal.name, 0.0))
        if math.isnan(value):
            value = 0.0
        low = signal.minimum if signal.minimum is not None else -math.inf
        high = signal.maximum if signal.maximum is not None else math.inf
        values[signal.name] = min(max(value, low), high)
    data = bytearray(message.encode(values, scaling=True, strict=False))
    if spec.crc_byte is not None and spec.e2e_data_id is not None:
        data[spec.crc_byte] = e2e_crc(spec.e2e_data_id, bytes(data[:spec.crc_byte]))
    if spec.checksum == CHECKSUM_TOYOTA:
        data[-1] = toyota_checksum(spec.frame_id, bytes(data))
    return bytes(data)


@pytest.mark.parametrize(('label', 'database'), DATABASES, ids=[d[0] for d in DATABASES])
def test_network_encode_equals_cantools(label: str, database: Database) -> None:
    """VehicleNetwork.encode (compiled where it can) == the cantools path, byte for byte,
    including the saturation, the counter, E2E CRCs and refused values."""
    network = VehicleNetwork(database, label)
    rng = np.random.Generator(np.random.PCG64(sum(label.encode())))
    compiled = 0
    for message in database.messages:
        compiled += network._compile(message.name, network.spec(message.name))[2] is not None
        for _ in range(EXAMPLES):
            signals = _signals(message, rng)
            counter = int(rng.integers(0, 15))
            fast = _outcome(network.encode, message.name, signals, counter)
            slow = _outcome(_reference_encode, network, message.name, signals,
                            counter)
            assert fast == slow, (label, message.name, signals, counter)
    covered = [m for m in database.messages if not m.is_multiplexed()]
    assert compiled >= len(covered) // 2, (label, compiled, len(database.messages))


@pytest.mark.parametrize(('label', 'database'), DATABASES, ids=[d[0] for d in DATABASES])
def test_compiled_encoder_without_bounds_equals_cantools(label: str, database: Database) -> None:
    """With no saturation at all, values past a signal's width reach the packing: the
    compiled encoder raises OverflowError exactly when cantools refuses the value."""
    rng = np.random.Generator(np.random.PCG64(7 + sum(label.encode())))
    for message in database.messages:
        bounds = tuple((s.name, -math.inf, math.inf) for s in message.signals)
        encoder = compile_encoder(message, bounds, None)
        if encoder is None:
            continue
        for _ in range(EXAMPLES):
            values = {name: float(value) for name, value in _signals(message, rng).items()
                      if not math.isnan(float(value))}
            full = {s.name: values.get(s.name, 0.0) for s in message.signals}
            fast = _outcome(encoder, values, 0)
            slow = _outcome(functools.partial(message.encode, scaling=True, strict=False), full)
            if fast == 'OverflowError':
                assert isinstance(slow, str), (label, message.name, values, slow)
            else:
                assert fast == slow, (label, message.name, values)


def test_shipped_messages_are_compiled() -> None:
    """Every message a simdat ECU sends in the shipped presets has a compiled encoder."""
    for name, database in DATABASES[:2]:
        network = VehicleNetwork(database, name)
        missing = [m.name for m in database.messages
                   if not m.is_multiplexed()
                   and network._compile(m.name, network.spec(m.name))[2] is None]
        if name == 'simdat_vehicle.dbc':
            assert missing == []
        else:   # opendbc's overlapping signals stay with cantools
            assert len(missing) < len(database.messages) // 4, missing


def test_overlapping_signals_keep_cantools() -> None:
    """cantools shifts a signal that overlaps the one before it; such a message is not
    compiled (its bytes come from cantools)."""
    dbc = ('VERSION ""\nBS_:\nBU_: A\nBO_ 256 M: 2 A\n'
           ' SG_ X : 0|8@1+ (1,0) [0|255] "" A\n SG_ Y : 4|8@1+ (1,0) [0|255] "" A\n')
    database = cantools.database.load_string(dbc, 'dbc', strict=False)
    message = database.get_message_by_name('M')
    bounds = tuple((s.name, -math.inf, math.inf) for s in message.signals)
    assert compile_encoder(message, bounds, None) is None


@pytest.mark.parametrize('preset', sorted(PRESETS))
def test_preset_network_encode_equals_cantools(preset: str) -> None:
    """Each preset's network (its checksum scheme and senders) encodes cantools' bytes for
    every message its ECUs send."""
    network = VehicleNetwork.for_vehicle(load_preset(preset).can)
    rng = np.random.Generator(np.random.PCG64(sum(preset.encode())))
    sent = [spec.name for ecu in network.transmitters for spec in network.specs_sent_by(ecu)]
    assert sent
    for name in sent:
        message = network.database.get_message_by_name(name)
        for _ in range(EXAMPLES):
            signals = _signals(message, rng)
            counter = int(rng.integers(0, 15))
            assert _outcome(network.encode, name, signals, counter) == \
                _outcome(_reference_encode, network, name, signals, counter), name


def _exact(decoded: dict[str, float] | str) -> object:
    """Keys in order and each float's bits (so -0.0 and 0.0 differ)."""
    if isinstance(decoded, str):
        return decoded
    return [(name, struct.pack('<d', value), type(value)) for name, value in decoded.items()]


def _reference_decode(message: Message, data: bytes) -> dict[str, float]:
    """VehicleNetwork.decode as it was before the compiled decoder."""
    decoded = message.decode(data, decode_choices=False, scaling=True)
    return {k: float(v) for k, v in decoded.items()}  # type: ignore[union-attr,arg-type]


@pytest.mark.parametrize(('label', 'database'), DATABASES, ids=[d[0] for d in DATABASES])
def test_network_decode_equals_cantools(label: str, database: Database) -> None:
    """VehicleNetwork.decode (compiled where it can) == cantools' values as floats, key order
    and float bits included, on random payloads, all-ones and all-zeros; other lengths go to
    cantools (an error, or its trimmed decode)."""
    network = VehicleNetwork(database, label)
    rng = np.random.Generator(np.random.PCG64(3 + sum(label.encode())))
    compiled = 0
    for message in database.messages:
        compiled += compile_decoder(message) is not None
        n = message.length
        payloads = [bytes(n), b'\xff' * n, bytes(n + 1), bytes(max(0, n - 1))]
        payloads += [rng.bytes(n) for _ in range(EXAMPLES)]
        for data in payloads:
            fast = _outcome(network.decode, message.frame_id, data)
            slow = _outcome(_reference_decode, message, data)
            if isinstance(slow, str):
                assert fast == 'NetworkError', (label, message.name, data.hex())
            else:
                assert _exact(fast) == _exact(slow), (label, message.name, data.hex())
    covered = [m for m in database.messages if not m.is_multiplexed()]
    assert compiled >= len(covered) // 2, (label, compiled, len(database.messages))


def test_shipped_messages_have_compiled_decoders() -> None:
    """Every message of the simdat DBC decodes without cantools."""
    _, database = DATABASES[0]
    assert [m.name for m in database.messages if compile_decoder(m) is None] == []
