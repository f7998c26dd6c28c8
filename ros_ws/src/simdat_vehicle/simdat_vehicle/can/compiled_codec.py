"""A compiled encoder and decoder per DBC message: the ECUs' transmit and receive paths
without cantools' per-frame work.

``VehicleNetwork.encode`` saturates each physical value to its DBC range and lets cantools
encode the message (``Message.encode(scaling=True, strict=False)``): per frame that builds a
dict of raw values, packs it twice through bitstruct (one format for the big-endian signals,
one for the little-endian ones) and joins the two. Here each message is compiled once into one
Python function that does the same arithmetic on the same Python numbers and places each raw
value with a shift into one integer, so the bytes are cantools' bytes
(``simdat_vehicle/test/test_compiled_codec.py`` checks it on every message of the shipped
DBCs and of opendbc's Toyota DBCs, with values inside and outside the ranges):

- saturation: ``min(max(value, minimum), maximum)`` written as the two comparisons it makes;
  NaN becomes 0.0 and a missing signal 0.0, as ``VehicleNetwork.encode`` does;
- physical -> raw: the conversion cantools would call, copied operation for operation
  (identity ``round(v)``, linear ``round((v - offset) / scale)``, integer-linear with its
  ``divmod`` exact path); a signal with value names uses its numeric conversion;
- packing: Intel (little-endian) signals at ``raw << start`` in the frame read as a
  little-endian integer; Motorola (big-endian) signals at ``raw << (8 length - msb - bits)``
  in the frame read as a big-endian integer (``msb`` = cantools' network bit number of the
  start bit); signed values in two's complement of their width.

A raw value outside its signal's width, which bitstruct refuses with an error, makes the
compiled function raise ``OverflowError``; the caller then calls cantools, which raises its
own error (or encodes), so behaviour outside the fast path stays cantools'. Messages the
compiler does not cover (multiplexed, container, float-typed, overlapping or out-of-frame
signals, an unknown conversion) get no compiled encoder and keep the cantools path. The E2E
CRC byte and Toyota's checksum byte are generated into the encoder when asked for (the same
byte replacements ``VehicleNetwork.encode`` made after cantools). Equality holds for the
cantools pinned in requirements.txt; the test is what says so after an upgrade.

The decoder is the inverse for ``VehicleNetwork.decode`` (``Message.decode(decode_choices=
False, scaling=True)``, each value as a Python float, in ``message.signals`` order): each raw
value shifted and masked out of the frame read as one integer per byte order, sign-extended,
then ``raw * scale + offset`` as cantools' conversion computes it. It takes frames of exactly
the message's length; others (truncated, excess bytes) go to cantools.
"""

from __future__ import annotations

import math
from typing import Callable, Mapping

from cantools.database.can import Message, Signal
from cantools.database.conversion import (
    IdentityConversion,
    LinearConversion,
    LinearIntegerConversion,
    NamedSignalConversion,
)

from simdat_vehicle.can.e2e import CRC_TABLE, e2e_start_state

CompiledEncoder = Callable[[Mapping[str, float], int], bytes]
"""(physical values by signal name, alive counter) -> payload bytes."""
CompiledDecoder = Callable[[bytes], dict[str, float]]
"""payload bytes of the message's length -> physical values by signal name."""


def _network_msb(start: int) -> int:
    """cantools' network bit number of a Motorola start bit (utils.start_bit)."""
    return 8 * (start // 8) + (7 - start % 8)


def _placement(signal: Signal, frame_bits: int) -> tuple[int, str] | None:
    """(shift of the raw value's LSB in its byte-order integer, 'le' or 'be'), or None if the
    signal does not fit in a frame of ``frame_bits`` bits or is not 1 to 64 bits wide."""
    width = signal.length
    if width <= 0 or width > 64:
        return None
    if signal.byte_order == 'little_endian':
        if signal.start < 0 or signal.start + width > frame_bits:
            return None
        return signal.start, 'le'
    msb = _network_msb(signal.start)
    shift = frame_bits - msb - width
    if msb < 0 or shift < 0:
        return None
    return shift, 'be'


def _raw_lines(conversion: object, src: str) -> list[str] | None:
    """Lines that set ``r`` to the raw value of the physical value in ``src``, exactly as
    cantools' ``numeric_scaled_to_raw`` computes it; None for a conversion not covered."""
    if isinstance(conversion, NamedSignalConversion):
        conversion = conversion._conversion
    if getattr(conversion, 'is_float', True):
        return None
    if type(conversion) is IdentityConversion:
        return [f'r = round({src})']
    if type(conversion) is LinearIntegerConversion:
        scale, offset = conversion.scale, conversion.offset
        if not (isinstance(scale, int) and isinstance(offset, int)) or scale == 0:
            return None
        return [f'x = {src} - {offset!r}',
                f'q, m = divmod(x, {scale!r})',
                f'r = round(q if m == 0 else x / {scale!r})']
    if type(conversion) is LinearConversion:
        factor, shift = conversion.scale, conversion.offset
        if not all(isinstance(c, (int, float)) and math.isfinite(c) for c in (factor, shift)):
            return None
        if factor == 0:
            return None
        return [f'r = round(({src} - {shift!r}) / {factor!r})']
    return None


def _numeric_raw(conversion: object, value: float) -> int:
    """The raw value cantools computes for ``value`` (compile-time range proof only)."""
    if isinstance(conversion, NamedSignalConversion):
        conversion = conversion._conversion
    return int(conversion.numeric_scaled_to_raw(value))  # type: ignore[attr-defined]


def _literal(value: float) -> str | None:
    """A Python literal of a finite int or float that evaluates to the same object value and
    type (repr round-trips floats exactly); None for an infinite bound (no comparison)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f'bound {value!r} is not a number')
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return repr(value)


def _packs_apart(message: Message) -> bool:
    """Whether cantools' two bitstruct formats place every signal at its own bits.

    cantools lays each byte order's signals out in one format, in start-bit order, with
    padding between them; overlapping signals (some real-car DBCs have them) shift the later
    ones, which a shift-and-or encoder would not reproduce: those messages keep cantools.
    """
    intel = sorted((s.start, s.length) for s in message.signals
                   if s.byte_order == 'little_endian')
    motorola = sorted((_network_msb(s.start), s.length) for s in message.signals
                      if s.byte_order != 'little_endian')
    for layout in (intel, motorola):
        end = 0
        for first, width in layout:
            if first < end:
                return False
            end = first + width
    return True


def compile_encoder(message: Message, bounds: tuple[tuple[str, float, float], ...],
                    counter_signal: str | None, *, e2e: tuple[int, int] | None = None,
                    toyota_frame_id: int | None = None) -> CompiledEncoder | None:
    """The compiled encoder of ``message`` with ``VehicleNetwork.encode``'s semantics.

    ``bounds`` gives each signal's (name, low, high) saturation bounds in ``message.signals``
    order (low/high may be +-inf); ``counter_signal`` is set from the counter argument as is,
    without saturation. ``e2e`` = (CRC byte, data ID): that byte is then replaced by the
    E2E CRC of the bytes before it (``e2e.e2e_crc``); ``toyota_frame_id``: the last byte is
    then replaced by Toyota's checksum (``database.toyota_checksum``), after the CRC, as
    ``VehicleNetwork.encode`` does. None when the message is not covered (the caller keeps
    cantools).
    """
    if message.is_container or message.is_multiplexed():
        return None
    length = message.length
    if (e2e is not None and not 0 <= e2e[0] < length) or (
            toyota_frame_id is not None and length < 1):
        return None   # the byte to replace is not in the frame: cantools' path raises
    frame_bits = 8 * length
    if not _packs_apart(message):
        return None
    body: list[str] = ['get = signals.get', 'le = 0', 'be = 0']
    any_le = any_be = False
    for signal, (name, low, high) in zip(message.signals, bounds, strict=True):
        if signal.name != name:
            return None
        placement = _placement(signal, frame_bits)
        if placement is None:
            return None
        shift, target = placement
        width = signal.length
        if signal.is_signed:
            lowest, highest = -(1 << (width - 1)), (1 << (width - 1)) - 1
        else:
            lowest, highest = 0, (1 << width) - 1
        any_le |= target == 'le'
        any_be |= target == 'be'
        if name == counter_signal:
            lines = ['v = counter']
            checked = True
        else:
            lines = [f'v = float(get({name!r}, 0.0))', 'if v != v:', '    v = 0.0']
            low_text, high_text = _literal(low), _literal(high)
            if low_text is not None:
                lines += [f'if v < {low_text}:', f'    v = {low_text}']
            if high_text is not None:
                lines += [f'if v > {high_text}:', f'    v = {high_text}']
            checked = low_text is None or high_text is None
            if not checked:
                # raw(v) is monotonic in v: both bounds' raws in range proves every v's.
                try:
                    ends = (_numeric_raw(signal.conversion, low),
                            _numeric_raw(signal.conversion, high))
                except (ValueError, OverflowError, TypeError, ZeroDivisionError):
                    return None
                checked = not all(lowest <= end <= highest for end in ends)
        raw = _raw_lines(signal.conversion, 'v')
        if raw is None:
            return None
        lines += raw
        if checked:
            lines += [f'if r < {lowest} or r > {highest}:', '    raise OverflowError(r)']
        value = f'(r & {(1 << width) - 1})' if signal.is_signed else 'r'
        lines.append(f'{target} |= {value} << {shift}' if shift else f'{target} |= {value}')
        body += lines
    if any_le and any_be:
        body.append(f"data = (be | int.from_bytes(le.to_bytes({length}, 'little'), 'big'))"
                    f".to_bytes({length}, 'big')")
    elif any_le:
        body.append(f"data = le.to_bytes({length}, 'little')")
    else:
        body.append(f"data = be.to_bytes({length}, 'big')")
    if e2e is not None:
        crc_byte, data_id = e2e
        body += [f'crc = {e2e_start_state(data_id)}',
                 f'for byte in data[:{crc_byte}]:',
                 '    crc = CRC_TABLE[crc ^ byte]',
                 f'data = data[:{crc_byte}] + bytes((crc ^ 255,)) + data[{crc_byte + 1}:]']
    if toyota_frame_id is not None:
        total = length
        address = toyota_frame_id
        while address:
            total += address & 0xFF
            address >>= 8
        body.append(f'data = data[:-1] + bytes((({total} + sum(data[:-1])) & 255,))')
    body.append('return data')
    source = 'def encode(signals, counter):\n' + ''.join(f'    {line}\n' for line in body)
    namespace: dict[str, object] = {'CRC_TABLE': CRC_TABLE}
    exec(compile(source, f'<dbc encoder {message.name}>', 'exec'), namespace)  # noqa: S102
    encoder: CompiledEncoder = namespace['encode']  # type: ignore[assignment]
    return encoder


def _scaled_expression(conversion: object, raw: str) -> str | None:
    """The expression cantools' ``raw_to_scaled(raw, decode_choices=False)`` evaluates."""
    if isinstance(conversion, NamedSignalConversion):
        conversion = conversion._conversion
    if getattr(conversion, 'is_float', True):
        return None
    if type(conversion) is IdentityConversion:
        return raw
    if type(conversion) in (LinearIntegerConversion, LinearConversion):
        scale, offset = conversion.scale, conversion.offset  # type: ignore[attr-defined]
        if not all(isinstance(c, (int, float)) and not isinstance(c, bool)
                   and math.isfinite(c) for c in (scale, offset)):
            return None
        return f'{raw} * {scale!r} + {offset!r}'
    return None


def compile_decoder(message: Message) -> CompiledDecoder | None:
    """The compiled decoder of ``message`` with ``VehicleNetwork.decode``'s semantics for a
    frame of exactly ``message.length`` bytes; None when the message is not covered."""
    if message.is_container or message.is_multiplexed() or not _packs_apart(message):
        return None
    length = message.length
    frame_bits = 8 * length
    body: list[str] = []
    names: list[str] = []
    any_le = any_be = False
    for index, signal in enumerate(message.signals):
        width = signal.length
        placement = _placement(signal, frame_bits)
        if placement is None:
            return None
        shift, source = placement
        any_le |= source == 'le'
        any_be |= source == 'be'
        scaled = _scaled_expression(signal.conversion, 'r')
        if scaled is None:
            return None
        body.append(f'r = ({source} >> {shift}) & {(1 << width) - 1}' if shift
                    else f'r = {source} & {(1 << width) - 1}')
        if signal.is_signed:
            body += [f'if r & {1 << (width - 1)}:', f'    r -= {1 << width}']
        body.append(f'v{index} = float({scaled})')
        names.append(f'{signal.name!r}: v{index}')
    head = []
    if any_le:
        head.append("le = int.from_bytes(data, 'little')")
    if any_be:
        head.append("be = int.from_bytes(data, 'big')")
    body = head + body + ['return {' + ', '.join(names) + '}']
    source = 'def decode(data):\n' + ''.join(f'    {line}\n' for line in body)
    namespace: dict[str, object] = {}
    exec(compile(source, f'<dbc decoder {message.name}>', 'exec'), namespace)  # noqa: S102
    decoder: CompiledDecoder = namespace['decode']  # type: ignore[assignment]
    return decoder
