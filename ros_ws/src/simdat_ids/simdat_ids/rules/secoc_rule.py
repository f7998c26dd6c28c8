"""SecOC: verify authenticated PDUs (AEB_COMMAND) as the in-vehicle IDS ECU, which holds the
key and the run seed, with the shared ``simdat_vehicle.can.secoc.SecOcVerifier``.

The rule is sequential (the verifier remembers the newest accepted freshness per data ID), so
it runs frame by frame; a frame delivered during tick k-1 is read at tick k, which offline is
``bus_time // tick_period + 1``, as in the lockstep client.

Unsecured senders: a message is *enforced* when the model says its training traffic verified
or once an authentic PDU of it has been seen in this stream. Until then, a PDU whose freshness
and MAC fields are all zero is a legacy unsecured frame and is not alerted (counted only);
any other failing PDU is.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.alerts import (
    RULE_SECOC,
    SEVERITY_HIGH,
    SEVERITY_MEDIUM,
    AlertBuilder,
    AlertColumns,
)
from simdat_ids.detection.frames import FrameBatch
from simdat_vehicle.can.secoc import SecOcLayout, SecOcVerdict, SecOcVerifier

_SEVERITY = {
    SecOcVerdict.MAC_FAILURE: SEVERITY_HIGH,
    SecOcVerdict.REPLAY: SEVERITY_HIGH,
    SecOcVerdict.FRESHNESS_FAILURE: SEVERITY_MEDIUM,
    SecOcVerdict.MALFORMED: SEVERITY_MEDIUM,
}


@dataclass(frozen=True)
class SecOcModel:
    """Per secured id key (sorted): whether benign training traffic verified (enforce)."""

    keys: tuple[int, ...] = ()
    enforced: tuple[bool, ...] = ()


@dataclass(frozen=True, slots=True)
class SecOcContext:
    """What the IDS ECU knows to verify: the run seed, the key and the tick period."""

    seed: int
    key: bytes
    tick_period_ns: int
    window_ticks: int = 3


@dataclass(frozen=True, slots=True)
class SecuredMessage:
    """A SecOC-protected message: name, frame key and PDU layout."""
    name: str
    frame_key: int
    layout: SecOcLayout


class SecOcChecker:
    """Stateful verifier over a stream of frames (one per run)."""

    def __init__(self, messages: Sequence[SecuredMessage], model: SecOcModel,
                 context: SecOcContext) -> None:
        self.messages = {m.frame_key: m for m in messages}
        self.context = context
        self.verifier = SecOcVerifier(context.seed, context.key, context.window_ticks)
        enforced = dict(zip(model.keys, model.enforced, strict=True))
        self._armed = {k: bool(enforced.get(k, False)) for k in self.messages}
        self.unsecured = 0  # zero-FV/MAC frames passed while not enforced

    def check(self, batch: FrameBatch) -> AlertColumns:
        """Verify the secured PDUs of a batch; alerts for MAC, freshness and replay failures."""
        out = AlertBuilder(RULE_SECOC)
        if not self.messages or len(batch) == 0:
            return out.build()
        keys = batch.key
        rows = np.nonzero(np.isin(keys, np.fromiter(self.messages, np.int64)))[0]
        for row in rows.tolist():
            pdu = batch.data[row, : batch.dlc[row]].tobytes()
            got = self.check_frame(int(keys[row]), pdu, int(batch.time_ns[row]))
            if got is not None:
                out.add(np.array([row]), np.array([1.0]), 0.0, got[0], got[1])
        return out.build()

    def check_frame(self, key: int, pdu: bytes, time_ns: int) -> tuple[int, str] | None:
        """Verify one frame of a secured id key (payload ``pdu``, bus time [ns]): None when it
        passes, else the alert's (severity, detail)."""
        msg = self.messages[key]
        tick = time_ns // self.context.tick_period_ns + 1
        result = self.verifier.verify(msg.layout, pdu, tick)
        if result.ok:
            self._armed[key] = True
            return None
        tail = pdu[msg.layout.authentic_bytes:]
        if not self._armed[key] and tail and not any(tail):
            self.unsecured += 1
            return None
        verdict = result.verdict
        return _SEVERITY[verdict], f'{msg.name} SecOC {verdict.value}'


def calibrate(batch: FrameBatch, messages: Sequence[SecuredMessage],
              context: SecOcContext | None) -> dict[int, tuple[int, int]]:
    """Per secured key: (frames, authentic frames) of benign traffic of one run."""
    out: dict[int, tuple[int, int]] = {}
    if context is None:
        return out
    verifier = SecOcVerifier(context.seed, context.key, context.window_ticks)
    keys = batch.key
    for msg in messages:
        rows = np.nonzero(keys == msg.frame_key)[0]
        ok = 0
        for row in rows.tolist():
            pdu = batch.data[row, : batch.dlc[row]].tobytes()
            tick = int(batch.time_ns[row]) // context.tick_period_ns + 1
            ok += verifier.verify(msg.layout, pdu, tick).ok
        out[msg.frame_key] = (int(rows.shape[0]), ok)
    return out
