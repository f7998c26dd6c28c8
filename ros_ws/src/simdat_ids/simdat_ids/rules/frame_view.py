"""One frame as the per-frame (streaming) rules see it, and scalar signal decoding.

The per-frame rule paths (``*_stream.py``) keep per-id state between frames instead of
re-running the vectorised rules over a context window; a ``FrameView`` carries what they
read of a frame: its row in the batch, id key, monotone-envelope time [ns] (as
``Features.time_ns``), DLC, payload and the signals it carries, decoded once, plus the
previous frame of the same id (``prev``, as ``Features.prev``). The arithmetic repeats the
vectorised path's operation for operation, so the values are the same floats
(tests/test_ids_stream_equality.py, test_frame_stream.py).
"""

from __future__ import annotations

from simdat_ids.detection.signals import SignalSpec


class ScalarSignal:
    """Decodes one signal, named as the profile names it, from a payload word (the
    vectorised ``signals.decode_raw``)."""

    __slots__ = ('name', 'spec', 'needed', 'big_endian', 'shift', 'mask', 'sign', 'scale',
                 'offset', 'si_factor')

    def __init__(self, name: str, spec: SignalSpec) -> None:
        self.name = name
        self.spec = spec
        self.needed = spec.bytes_needed
        self.big_endian = spec.big_endian
        self.shift = spec.big_endian_shift if spec.big_endian else spec.start_bit
        self.mask = (1 << spec.length) - 1
        self.sign = (1 << (spec.length - 1)) if spec.signed else 0
        self.scale = spec.scale
        self.offset = spec.offset
        self.si_factor = spec.si_factor

    def raw(self, f: FrameView) -> int:
        """The raw integer in frame ``f``'s payload (zero-padded to 8 bytes)."""
        raw = ((f.word_be() if self.big_endian else f.word_le) >> self.shift) & self.mask
        if self.sign and raw >= self.sign:
            raw -= self.sign << 1
        return raw


class FrameView:
    """A frame of the stream: row in its batch, id key, envelope time [ns], DLC, payload
    (8 bytes, zero beyond the DLC) and the words it reads as; ``raw``/``phys`` the signals it
    carries (DLC long enough) by name; ``prev`` the previous frame of the same id."""

    __slots__ = ('row', 'key', 't', 'dlc', 'data', 'word_le', '_word_be', 'raw', 'phys',
                 'prev')

    def __init__(self, row: int, key: int, t: int, dlc: int, data: bytes,
                 prev: FrameView | None) -> None:
        self.row = row
        self.key = key
        self.t = t
        self.dlc = dlc
        self.data = data
        self.word_le = int.from_bytes(data, 'little')
        self._word_be = -1  # read on demand: most layouts are little endian
        self.raw: dict[str, int] = {}
        self.phys: dict[str, float] = {}
        self.prev = prev

    def word_be(self) -> int:
        """The payload read as one big-endian 64-bit word."""
        if self._word_be < 0:
            self._word_be = int.from_bytes(self.data, 'big')
        return self._word_be

    def decode(self, signals: list[ScalarSignal]) -> None:
        """Decode the signals of this frame's id that its DLC carries."""
        # ScalarSignal.raw inlined: this runs for every signal of every frame.
        dlc, raws, phys, le = self.dlc, self.raw, self.phys, self.word_le
        for sig in signals:
            if dlc >= sig.needed:
                raw = ((self.word_be() if sig.big_endian else le) >> sig.shift) & sig.mask
                if sig.sign and raw >= sig.sign:
                    raw -= sig.sign << 1
                raws[sig.name] = raw
                phys[sig.name] = raw * sig.scale + sig.offset

    def raw_of(self, sig: ScalarSignal) -> int:
        """The raw value of ``sig`` in this payload, carried or not (zero-padded bytes)."""
        got = self.raw.get(sig.name)
        return sig.raw(self) if got is None else got
