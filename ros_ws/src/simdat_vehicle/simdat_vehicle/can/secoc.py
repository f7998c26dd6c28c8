"""AUTOSAR SecOC for classic CAN: authentic PDU | truncated freshness value | truncated MAC.

- Freshness is bound to the tick (paper eq. 3): FV(t_k) = Hash(seed || t_k), here the first
  8 bytes (big-endian, 64 bit) of SHA-256 over the seed and the tick, each as an 8-byte
  big-endian unsigned integer. Replaying a run with the same seed gives the same FVs, so
  verification outcomes are deterministic.
- MAC = AES-128-CMAC (RFC 4493) over data ID (16 bit, big-endian) || authentic PDU || full FV
  (8 bytes, big-endian). The PDU carries the least significant ``freshness_bits`` of the FV
  and the most significant ``mac_bits`` of the MAC (AUTOSAR truncation), in that order.
- AEB_COMMAND (0xA0): bytes 0-3 authentic PDU, byte 4 FV (8 bit), bytes 5-7 MAC (24 bit).

The receiver accepts FVs of the ticks [k - window_ticks, k] when it reads at tick k (a frame
queued in tick k-1 is read at k; a backlogged one later), newer than the last one it accepted
for that data ID; everything else is a replay, a stale frame or a forgery, and is counted.
"""

from __future__ import annotations

import enum
import functools
import hashlib
import hmac
from dataclasses import dataclass

from cryptography.hazmat.primitives import cmac
from cryptography.hazmat.primitives.ciphers import algorithms

# The RFC 4493 example key. A TEST key, public: scenarios that mean it configure their own.
DEFAULT_TEST_KEY = bytes.fromhex('2b7e151628aed2a6abf7158809cf4f3c')
KEY_BYTES = 16
DEFAULT_WINDOW_TICKS = 3


def aes_cmac(key: bytes, message: bytes) -> bytes:
    """AES-128-CMAC of ``message`` (16 bytes)."""
    mac = cmac.CMAC(algorithms.AES(key))
    mac.update(message)
    return mac.finalize()


@functools.lru_cache(maxsize=16)
def keyed_cmac(key: bytes) -> cmac.CMAC:
    """A keyed AES-128-CMAC template: ``copy()`` it per message (about 6x cheaper than keying
    a new one each time; the template itself is never updated). One per key and process, so
    the MACs of a tick are memoised across the sender and the receivers (``_cmac``)."""
    return cmac.CMAC(algorithms.AES(key))


@functools.lru_cache(maxsize=256)
def freshness_value(seed: int, tick: int) -> int:
    """FV(t_k) = first 8 bytes of SHA-256(seed || tick), as a 64-bit unsigned integer.

    Memoised (a pure function): the sender and every verifier of one process ask for the same
    few ticks, and a simulated run runs them all in one process."""
    digest = hashlib.sha256(seed.to_bytes(8, 'big') + tick.to_bytes(8, 'big')).digest()
    return int.from_bytes(digest[:8], 'big')


def _check_key(key: bytes) -> bytes:
    if len(key) != KEY_BYTES:
        raise ValueError(f'SecOC key: {len(key)} bytes, AES-128 needs {KEY_BYTES}')
    return bytes(key)


@dataclass(frozen=True, slots=True)
class SecOcLayout:
    """Where the SecOC fields sit in one secured PDU (from the DBC's SecOC attributes)."""

    data_id: int
    authentic_bytes: int
    freshness_bits: int = 8
    mac_bits: int = 24

    def __post_init__(self) -> None:
        if self.freshness_bits % 8 or self.mac_bits % 8 or not 0 < self.mac_bits <= 128:
            raise ValueError(f'SecOC data ID {self.data_id}: freshness and MAC lengths must be '
                             f'whole bytes, MAC at most 128 bits')
        if not 0 <= self.data_id <= 0xFFFF or not 0 < self.freshness_bits <= 64:
            raise ValueError(f'SecOC data ID {self.data_id}: out of range')

    @property
    def pdu_bytes(self) -> int:
        """Length of the secured PDU: authentic bytes plus truncated freshness value and MAC."""
        return self.authentic_bytes + (self.freshness_bits + self.mac_bits) // 8


def _mac(keyed: cmac.CMAC, layout: SecOcLayout, authentic: bytes, fv: int) -> bytes:
    return _cmac(keyed, layout.data_id.to_bytes(2, 'big') + authentic + fv.to_bytes(8, 'big'))[
        :layout.mac_bits // 8]


@functools.lru_cache(maxsize=256)
def _cmac(keyed: cmac.CMAC, message: bytes) -> bytes:
    """AES-CMAC of ``message`` under the keyed template ``keyed`` (memoised per template and
    message: the sender and the receivers of one process compute the same MACs of a tick)."""
    mac = keyed.copy()
    mac.update(message)
    return mac.finalize()


class SecOcSender:
    """Secures PDUs; stateless, since the freshness value is a function of seed and tick."""

    def __init__(self, seed: int, key: bytes = DEFAULT_TEST_KEY) -> None:
        self._seed = seed
        self._key = _check_key(key)
        self._cmac = keyed_cmac(self._key)

    def protect(self, layout: SecOcLayout, authentic: bytes, tick: int) -> bytes:
        """The secured PDU: authentic bytes, truncated FV of ``tick``, truncated MAC."""
        if len(authentic) != layout.authentic_bytes:
            raise ValueError(f'SecOC data ID {layout.data_id}: authentic PDU is '
                             f'{len(authentic)} bytes, layout says {layout.authentic_bytes}')
        fv = freshness_value(self._seed, tick)
        fv_bytes = layout.freshness_bits // 8
        truncated = (fv & ((1 << layout.freshness_bits) - 1)).to_bytes(fv_bytes, 'big')
        return bytes(authentic) + truncated + _mac(self._cmac, layout, bytes(authentic), fv)


class SecOcVerdict(enum.Enum):
    """Outcome of verifying one secured PDU."""
    AUTHENTIC = 'authentic'
    MAC_FAILURE = 'mac_failure'       # FV matched a tick in the window, the MAC did not
    REPLAY = 'replay'                 # a correct PDU of a tick already accepted (or older)
    FRESHNESS_FAILURE = 'freshness'   # truncated FV matches no tick of the window
    MALFORMED = 'malformed'           # wrong PDU length


@dataclass(frozen=True, slots=True)
class SecOcResult:
    """A verification verdict with the authentic payload and the tick whose freshness matched."""
    verdict: SecOcVerdict
    authentic: bytes
    tick: int | None = None  # the tick whose FV verified, for AUTHENTIC and REPLAY

    @property
    def ok(self) -> bool:
        """True for an authentic, fresh PDU."""
        return self.verdict is SecOcVerdict.AUTHENTIC


@dataclass(frozen=True, slots=True)
class SecOcCounters:
    """Verdicts counted since the verifier was created."""
    accepted: int = 0
    mac_failures: int = 0
    replays: int = 0
    freshness_failures: int = 0
    malformed: int = 0


class SecOcVerifier:
    """Receiver side: verifies secured PDUs and remembers the newest FV accepted per data ID."""

    def __init__(self, seed: int, key: bytes = DEFAULT_TEST_KEY,
                 window_ticks: int = DEFAULT_WINDOW_TICKS) -> None:
        if window_ticks < 0:
            raise ValueError(f'SecOC window_ticks={window_ticks}: must be >= 0')
        self._seed = seed
        self._key = _check_key(key)
        self._cmac = keyed_cmac(self._key)
        self.window_ticks = window_ticks
        self._last_tick: dict[int, int] = {}
        self._fv: dict[int, int] = {}  # FV per tick of the recent windows (a pure function)
        self._counts = {verdict: 0 for verdict in SecOcVerdict}

    @property
    def counters(self) -> SecOcCounters:
        """Verdicts so far, by kind."""
        c = self._counts
        return SecOcCounters(c[SecOcVerdict.AUTHENTIC], c[SecOcVerdict.MAC_FAILURE],
                             c[SecOcVerdict.REPLAY], c[SecOcVerdict.FRESHNESS_FAILURE],
                             c[SecOcVerdict.MALFORMED])

    @property
    def mac_failures(self) -> int:
        """PDUs whose freshness matched but whose MAC did not."""
        return self._counts[SecOcVerdict.MAC_FAILURE]

    def verify(self, layout: SecOcLayout, pdu: bytes, tick: int) -> SecOcResult:
        """Verify a secured PDU read at ``tick``; accepted FVs cannot be accepted again."""
        result = self._check(layout, bytes(pdu), tick)
        self._counts[result.verdict] += 1
        if result.ok and result.tick is not None:
            self._last_tick[layout.data_id] = result.tick
        return result

    def _freshness(self, tick: int) -> int:
        fv = self._fv.get(tick)
        if fv is None:
            if len(self._fv) > 4 * (self.window_ticks + 2):
                self._fv.clear()  # only the last few ticks are ever asked again
            fv = self._fv[tick] = freshness_value(self._seed, tick)
        return fv

    def _check(self, layout: SecOcLayout, pdu: bytes, tick: int) -> SecOcResult:
        if len(pdu) != layout.pdu_bytes:
            return SecOcResult(SecOcVerdict.MALFORMED, pdu[:layout.authentic_bytes])
        authentic = pdu[:layout.authentic_bytes]
        fv_end = layout.authentic_bytes + layout.freshness_bits // 8
        received_fv = int.from_bytes(pdu[layout.authentic_bytes:fv_end], 'big')
        received_mac = pdu[fv_end:]
        mask = (1 << layout.freshness_bits) - 1
        last = self._last_tick.get(layout.data_id, -1)
        matched = False
        replay_tick = None
        # Newest first: with an 8-bit FV two ticks of the window may share the truncated value.
        for candidate in range(tick, max(-1, tick - self.window_ticks - 1), -1):
            fv = self._freshness(candidate)
            if fv & mask != received_fv:
                continue
            matched = True
            if hmac.compare_digest(_mac(self._cmac, layout, authentic, fv), received_mac):
                if candidate > last:
                    return SecOcResult(SecOcVerdict.AUTHENTIC, authentic, candidate)
                replay_tick = candidate if replay_tick is None else replay_tick
        if replay_tick is not None:
            return SecOcResult(SecOcVerdict.REPLAY, authentic, replay_tick)
        if matched:
            return SecOcResult(SecOcVerdict.MAC_FAILURE, authentic)
        return SecOcResult(SecOcVerdict.FRESHNESS_FAILURE, authentic)
