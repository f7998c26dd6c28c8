"""The vehicle network: the DBC-described messages, encoded and decoded through cantools."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import cantools
from cantools.database.can import Database, Message

from simdat_vehicle.can.compiled_codec import (
    CompiledDecoder,
    CompiledEncoder,
    compile_decoder,
    compile_encoder,
)
from simdat_vehicle.can.e2e import e2e_crc
from simdat_vehicle.can.secoc import SecOcLayout, SecOcResult, SecOcSender, SecOcVerifier
from simdat_vehicle.errors import NetworkError
from simdat_vehicle.vehicle_params import CanParams

NS_PER_MS = 1_000_000
SEND_CYCLIC = 'cyclic'
SEND_EVENT = 'event'
SEND_CYCLIC_EVENT = 'cyclic_event'
CHECKSUM_NONE = 'none'
CHECKSUM_TOYOTA = 'toyota'
SIMDAT_DBC = 'simdat_vehicle.dbc'


def toyota_checksum(frame_id: int, data: bytes) -> int:
    """Toyota's frame checksum: (length + id bytes + every byte but the last) mod 256.

    The algorithm opendbc uses for toyota_* DBCs (opendbc/car/toyota/toyotacan.py).
    """
    total = len(data)
    address = frame_id
    while address:
        total += address & 0xFF
        address >>= 8
    return (total + sum(data[:-1])) & 0xFF


@dataclass(frozen=True, slots=True)
class MessageSpec:
    """What an ECU needs to know to send one DBC message on its schedule."""

    name: str
    frame_id: int
    length: int
    sender: str
    cycle_time_ns: int
    start_delay_ns: int
    e2e_data_id: int | None
    counter_signal: str | None
    crc_signal: str | None
    crc_byte: int | None
    secoc: bool
    secoc_layout: SecOcLayout | None = None
    send_type: str = SEND_CYCLIC
    """SEND_CYCLIC, SEND_EVENT or SEND_CYCLIC_EVENT (DBC GenMsgSendType)."""
    delay_time_ns: int = 0
    """Least time between two transmissions of the message (GenMsgDelayTime)."""
    fast_cycle_ns: int = 0
    """Cycle of the repetitions after an event (GenMsgCycleTimeFast)."""
    repetitions: int = 0
    """Extra transmissions at the fast cycle after an event (GenMsgNrOfRepetition)."""
    event_signals: tuple[str, ...] = ()
    """Signals whose change triggers a transmission (GenSigSendType OnChange*)."""
    checksum: str = CHECKSUM_NONE
    """CHECKSUM_NONE or CHECKSUM_TOYOTA (last byte: opendbc's toyota_checksum algorithm)."""

    @property
    def cyclic(self) -> bool:
        """Sent on its cycle time (cyclic or cyclic-and-event with a cycle)."""
        return self.send_type != SEND_EVENT and self.cycle_time_ns > 0

    @property
    def event_triggered(self) -> bool:
        """Sent on a change of one of its event signals."""
        return self.send_type != SEND_CYCLIC and bool(self.event_signals)


def _attribute(message: Message, name: str, default: int) -> int:
    attributes = message.dbc.attributes if message.dbc is not None else {}
    if name in attributes:
        return int(attributes[name].value)
    return default


def _enum_attribute(owner: object, definitions: Mapping[str, object], name: str) -> str:
    """The text of an ENUM attribute (cantools keeps the index), its default when unset."""
    specifics = getattr(owner, 'dbc', None)
    attributes = specifics.attributes if specifics is not None else {}
    definition = definitions.get(name)
    choices = getattr(definition, 'choices', None) or ()
    if name in attributes:
        value = attributes[name].value
        if isinstance(value, int) and 0 <= value < len(choices):
            return str(choices[value])
        return str(value)
    return str(getattr(definition, 'default_value', '') or '')


def send_type_of(text: str, cycle_time_ms: int) -> str:
    """GenMsgSendType text -> SEND_*; Vector's 'Cyclic' / 'Spontaneous' / 'CyclicAndSpontaneous'
    names and this project's 'Event' / 'CyclicAndEvent' are both understood. Without a send
    type a message with a cycle time is cyclic."""
    low = text.lower()
    eventish = any(w in low for w in ('event', 'spontaneous', 'onchange', 'onwrite'))
    if eventish and ('cyclic' in low or 'periodic' in low):
        return SEND_CYCLIC_EVENT
    if eventish:
        return SEND_EVENT
    return SEND_CYCLIC if cycle_time_ms > 0 or 'cyclic' in low else SEND_EVENT


def _secoc_layout(message: Message) -> SecOcLayout | None:
    if _attribute(message, 'SecOC', 0) != 1:
        return None
    freshness_bits = _attribute(message, 'SecOCFreshnessValueLength', 8)
    mac_bits = _attribute(message, 'SecOCMacLength', 24)
    authentic_bytes = message.length - (freshness_bits + mac_bits) // 8
    try:
        return SecOcLayout(_attribute(message, 'SecOCDataId', message.frame_id),
                           authentic_bytes, freshness_bits, mac_bits)
    except ValueError as err:
        raise NetworkError(f'message {message.name}: bad SecOC attributes: {err}') from err


def _spec(message: Message, definitions: Mapping[str, object]) -> MessageSpec:
    counter = next((s.name for s in message.signals if s.name.endswith('AliveCounter')), None)
    crc = next((s for s in message.signals if s.name.endswith('CRC')), None)
    data_id = _attribute(message, 'E2EDataId', 0)
    cycle_ms = message.cycle_time or 0
    events = tuple(s.name for s in message.signals if _enum_attribute(
        s, definitions, 'GenSigSendType').lower().startswith('onchange'))
    return MessageSpec(
        name=message.name,
        frame_id=message.frame_id,
        length=message.length,
        sender=message.senders[0] if message.senders else '',
        cycle_time_ns=(message.cycle_time or 0) * NS_PER_MS,
        start_delay_ns=_attribute(message, 'GenMsgStartDelayTime', 0) * NS_PER_MS,
        e2e_data_id=data_id if crc is not None else None,
        counter_signal=counter,
        crc_signal=crc.name if crc is not None else None,
        crc_byte=crc.start // 8 if crc is not None else None,
        secoc=_attribute(message, 'SecOC', 0) == 1,
        secoc_layout=_secoc_layout(message),
        send_type=send_type_of(_enum_attribute(message, definitions, 'GenMsgSendType'),
                               cycle_ms),
        delay_time_ns=_attribute(message, 'GenMsgDelayTime', 0) * NS_PER_MS,
        fast_cycle_ns=_attribute(message, 'GenMsgCycleTimeFast', 0) * NS_PER_MS,
        repetitions=_attribute(message, 'GenMsgNrOfRepetition', 0),
        event_signals=events,
    )


@functools.lru_cache(maxsize=8)
def _parsed_dbc(text: str, strict: bool) -> Any:
    """A packaged DBC's text parsed by cantools, once per process per (text, strict).

    Every ECU core, the attacker and the run's checks load the preset's DBC; parsing it costs
    ~15 ms each time, and nothing changes a parsed database (each VehicleNetwork keeps its
    own message specs), so the parse is shared. Keyed by the text: an edited file is parsed
    anew.
    """
    return cantools.database.load_string(text, 'dbc', strict=strict)


class VehicleNetwork:
    """The DBC of the vehicle, with per-message schedules and E2E protection."""

    def __init__(self, database: Database, source: str) -> None:
        self._db = database
        self.source = source
        definitions = database.dbc.attribute_definitions if database.dbc is not None else {}
        self._specs = {m.name: _spec(m, definitions) for m in database.messages}
        self._by_id = {m.frame_id: m for m in database.messages}
        # Per message: the cantools message, each signal's (name, low, high) saturation
        # bounds and its compiled encoder (None: cantools encodes it), made on first use.
        self._bounds: dict[str, tuple[Message, tuple[tuple[str, float, float], ...],
                                      CompiledEncoder | None]] = {}
        # Per CAN id: the message length and its compiled decoder (None: cantools decodes it).
        self._decoders: dict[int, tuple[int, CompiledDecoder | None]] = {}
        self.transmitters = tuple(sorted({s for m in database.messages for s in m.senders}))
        """The ECUs that send on this bus: the DBC's transmitters, or the preset's senders."""

    @classmethod
    def load(cls, path: Path | None = None) -> VehicleNetwork:
        """Load a DBC file; the packaged vehicle DBC by default."""
        try:
            if path is None:
                ref = resources.files('simdat_vehicle').joinpath('dbc/simdat_vehicle.dbc')
                loaded, source = _parsed_dbc(ref.read_text(), True), ref.name
            else:
                loaded, source = cantools.database.load_file(str(path)), str(path)
        except (OSError, cantools.database.UnsupportedDatabaseFormatError) as err:
            raise NetworkError(f'{path}: cannot load CAN database: {err}') from err
        if not isinstance(loaded, Database):
            raise NetworkError(f'{source}: not a CAN database (DBC)')
        return cls(loaded, source)

    @classmethod
    def for_vehicle(cls, can: CanParams) -> VehicleNetwork:
        """The packaged DBC a vehicle preset names, with the preset's per-message settings.

        Real-car DBCs (opendbc) name no simdat ECU as sender and carry no cycle times; the
        preset's ``can.messages`` gives both, and the checksum scheme. Those DBCs are loaded
        leniently (cantools strict=False): they contain overlapping signals in messages no
        simdat ECU sends.
        """
        ref = resources.files('simdat_vehicle').joinpath(f'dbc/{can.dbc}')
        try:
            loaded = _parsed_dbc(ref.read_text(), can.dbc == SIMDAT_DBC)
        except (OSError, cantools.database.UnsupportedDatabaseFormatError) as err:
            raise NetworkError(f'{can.dbc}: cannot load CAN database: {err}') from err
        if not isinstance(loaded, Database):
            raise NetworkError(f'{can.dbc}: not a CAN database (DBC)')
        network = cls(loaded, can.dbc)
        for name in sorted(can.messages):
            settings = can.messages[name]
            if name not in network._specs:
                raise NetworkError(f'{can.dbc}: vehicle can.messages names {name!r}, which the '
                                   'DBC does not define')
            network._specs[name] = replace(
                network._specs[name], sender=settings.sender,
                cycle_time_ns=int(round(settings.cycle_time_ms * NS_PER_MS)),
                send_type=SEND_CYCLIC, checksum=settings.checksum)
        if can.messages:  # a real-car DBC's transmitters are not the ECUs simdat runs
            network.transmitters = tuple(sorted({m.sender for m in can.messages.values()}))
        return network

    @property
    def database(self) -> Database:
        """The cantools database behind this network."""
        return self._db

    def spec(self, name: str) -> MessageSpec:
        """The schedule and protection of the message called name (NetworkError if unknown)."""
        try:
            return self._specs[name]
        except KeyError as err:
            raise NetworkError(f'{self.source}: no message named {name!r}') from err

    def specs_sent_by(self, ecu: str) -> tuple[MessageSpec, ...]:
        """Messages whose DBC transmitter is ecu, by ascending CAN id."""
        return tuple(sorted((s for s in self._specs.values() if s.sender == ecu),
                            key=lambda s: s.frame_id))

    def knows(self, frame_id: int) -> bool:
        """Whether the DBC defines CAN id frame_id."""
        return frame_id in self._by_id

    def _compile(self, name: str, spec: MessageSpec) -> tuple[
            Message, tuple[tuple[str, float, float], ...], CompiledEncoder | None]:
        """A message's saturation bounds and compiled encoder, once per network."""
        message = self._db.get_message_by_name(name)
        bounds = tuple(
            (signal.name,
             signal.minimum if signal.minimum is not None else -math.inf,
             signal.maximum if signal.maximum is not None else math.inf)
            for signal in message.signals)
        e2e = ((spec.crc_byte, spec.e2e_data_id)
               if spec.crc_byte is not None and spec.e2e_data_id is not None else None)
        toyota = spec.frame_id if spec.checksum == CHECKSUM_TOYOTA else None
        return message, bounds, compile_encoder(message, bounds, spec.counter_signal, e2e=e2e,
                                                toyota_frame_id=toyota)

    def encode(self, name: str, signals: Mapping[str, float], counter: int = 0, *,
               secoc: SecOcSender | None = None, tick: int = 0) -> bytes:
        """Encode physical values, saturated to the DBC ranges as a real ECU does.

        The alive counter and E2E CRC signals are filled in here. For a SecOC message the
        truncated FV of ``tick`` and the truncated MAC are filled in when ``secoc`` is given
        (MAC over the E2E-protected authentic bytes); without it they stay zero.
        """
        spec = self.spec(name)
        cached = self._bounds.get(name)
        if cached is None:
            cached = self._bounds[name] = self._compile(name, spec)
        message, bounds, compiled = cached
        data: bytes | None = None
        if compiled is not None:
            try:
                data = compiled(signals, counter)   # E2E CRC and checksum included
            except OverflowError:
                data = None   # a raw value outside its width: cantools says what it does
        if data is None:
            data = self._encode_cantools(spec, message, bounds, signals, counter)
        layout = spec.secoc_layout
        if secoc is None or layout is None:
            return data
        pdu = secoc.protect(layout, data[:layout.authentic_bytes], tick)
        return pdu + data[layout.pdu_bytes:]

    @staticmethod
    def _encode_cantools(spec: MessageSpec, message: Message,
                         bounds: tuple[tuple[str, float, float], ...],
                         signals: Mapping[str, float], counter: int) -> bytes:
        """The payload through cantools (what the compiled encoder reproduces)."""
        values: dict[str, float] = {}
        for signal_name, low, high in bounds:
            if signal_name == spec.counter_signal:
                values[signal_name] = counter
                continue
            value = float(signals.get(signal_name, 0.0))
            if math.isnan(value):
                value = 0.0
            values[signal_name] = min(max(value, low), high)
        data = bytearray(message.encode(values, scaling=True, strict=False))
        if spec.crc_byte is not None and spec.e2e_data_id is not None:
            data[spec.crc_byte] = e2e_crc(spec.e2e_data_id, bytes(data[:spec.crc_byte]))
        if spec.checksum == CHECKSUM_TOYOTA:
            data[-1] = toyota_checksum(spec.frame_id, bytes(data))
        return bytes(data)

    def verify_secoc(self, frame_id: int, data: bytes, verifier: SecOcVerifier,
                     tick: int) -> SecOcResult:
        """Verify a received SecOC frame read at ``tick`` (updates the verifier's state)."""
        message = self._by_id.get(frame_id)
        if message is None:
            raise NetworkError(f'{self.source}: unknown CAN id 0x{frame_id:X}')
        layout = self._specs[message.name].secoc_layout
        if layout is None:
            raise NetworkError(f'{self.source}: {message.name} (0x{frame_id:X}) is not '
                               'SecOC-protected')
        return verifier.verify(layout, data, tick)

    def decode(self, frame_id: int, data: bytes) -> dict[str, float]:
        """Physical signal values of a frame (NetworkError naming the id if it cannot decode)."""
        compiled = self._decoders.get(frame_id)
        if compiled is None:
            message = self._by_id.get(frame_id)
            if message is None:
                raise NetworkError(f'{self.source}: unknown CAN id 0x{frame_id:X}')
            compiled = self._decoders[frame_id] = (message.length, compile_decoder(message))
        length, decoder = compiled
        if decoder is not None and len(data) == length:
            return decoder(data)
        message = self._by_id[frame_id]
        try:
            decoded = message.decode(data, decode_choices=False, scaling=True)
        except Exception as err:  # cantools raises several unrelated types on short data
            raise NetworkError(f'{self.source}: cannot decode 0x{frame_id:X} '
                               f'({len(data)} bytes): {err}') from err
        return {k: float(v) for k, v in decoded.items()}  # type: ignore[union-attr,arg-type]

    def e2e_valid(self, frame_id: int, data: bytes) -> bool:
        """True if the frame carries no E2E CRC or a correct one."""
        message = self._by_id.get(frame_id)
        if message is None:
            return False
        spec = self._specs[message.name]
        if spec.checksum == CHECKSUM_TOYOTA:
            return len(data) == message.length and data[-1] == toyota_checksum(frame_id, data)
        if spec.crc_byte is None or spec.e2e_data_id is None:
            return True
        if len(data) <= spec.crc_byte:
            return False
        return data[spec.crc_byte] == e2e_crc(spec.e2e_data_id, bytes(data[:spec.crc_byte]))


def release_times_ns(spec: MessageSpec, tick: int, tick_period_ns: int) -> tuple[int, ...]:
    """Release times of a cyclic message that fall inside tick ``tick``.

    Releases are at start_delay + n * cycle_time; several may fall in one tick (10 ms messages
    in a 20 ms tick), or none (100 ms messages).
    """
    if spec.cycle_time_ns <= 0:
        return ()
    start = tick * tick_period_ns
    end = start + tick_period_ns
    first = max(0, -(-(start - spec.start_delay_ns) // spec.cycle_time_ns))
    times = []
    t = spec.start_delay_ns + first * spec.cycle_time_ns
    while t < end:
        times.append(t)
        t += spec.cycle_time_ns
    return tuple(times)
