"""Columnar CAN frame batches: what every rule works on (one numpy array per field)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from simdat_vehicle.can.frame import MAX_EXTENDED_ID, MAX_STANDARD_ID, NOT_SENT_NS, CanFrame

if TYPE_CHECKING:
    import can

# Extended ids are keyed with this bit set so 0x100 standard and 0x100 extended stay apart.
EXTENDED_KEY_BIT = 1 << 29


@dataclass(frozen=True, eq=False)
class FrameBatch:
    """N frames in bus order.

    ``time_ns`` is the bus time [ns] (simulated, or the log's timestamp); ``data`` is (N, 8)
    with bytes beyond ``dlc`` zeroed.
    """

    time_ns: np.ndarray
    arbitration_id: np.ndarray
    dlc: np.ndarray
    data: np.ndarray
    is_extended: np.ndarray

    def __len__(self) -> int:
        return int(self.time_ns.shape[0])

    @cached_property
    def key(self) -> np.ndarray:
        """int64 id key that separates standard from extended ids (computed once, read-only:
        a batch's arrays are not changed after it is made)."""
        key = self.arbitration_id.astype(np.int64) | (
            self.is_extended.astype(np.int64) * EXTENDED_KEY_BIT
        )
        key.setflags(write=False)
        return key

    @cached_property
    def py_columns(self) -> tuple[list[int], list[int], list[int], bytes]:
        """The batch as Python values, for per-frame loops: times [ns], id keys (as ``key``),
        DLCs and the payloads as one bytes of 8 per frame (computed once; ``from_frames``
        fills it from the frames themselves)."""
        return (self.time_ns.tolist(), self.key.tolist(), self.dlc.tolist(),
                np.ascontiguousarray(self.data).tobytes())

    @cached_property
    def _rows_by_key(self) -> dict[int, np.ndarray]:
        key = self.key
        order = np.argsort(key, kind='stable')
        keys, starts = np.unique(key[order], return_index=True)
        parts = np.split(order, starts[1:]) if keys.shape[0] else []
        return dict(zip(keys.tolist(), parts, strict=True))

    def rows_of_key(self, key: int) -> np.ndarray:
        """Rows (ascending) of the frames with id key ``key`` (do not modify)."""
        rows = self._rows_by_key.get(int(key))
        return rows if rows is not None else np.zeros(0, np.int64)

    @cached_property
    def derived(self) -> dict[Any, Any]:
        """Memo of arrays derived from this batch (decoded signals; see signals.decode)."""
        return {}

    def take(self, index: np.ndarray | slice) -> FrameBatch:
        """The frames at index (rows or a slice) as a new batch."""
        return FrameBatch(
            self.time_ns[index],
            self.arbitration_id[index],
            self.dlc[index],
            self.data[index],
            self.is_extended[index],
        )

    @staticmethod
    def empty() -> FrameBatch:
        """A batch with no frames."""
        return FrameBatch(
            np.zeros(0, np.int64),
            np.zeros(0, np.uint32),
            np.zeros(0, np.uint8),
            np.zeros((0, 8), np.uint8),
            np.zeros(0, bool),
        )

    @staticmethod
    def concat(batches: Sequence[FrameBatch]) -> FrameBatch:
        """The batches one after the other."""
        if not batches:
            return FrameBatch.empty()
        return FrameBatch(
            np.concatenate([b.time_ns for b in batches]),
            np.concatenate([b.arbitration_id for b in batches]),
            np.concatenate([b.dlc for b in batches]),
            np.concatenate([b.data for b in batches]),
            np.concatenate([b.is_extended for b in batches]),
        )

    @staticmethod
    def from_arrays(
        time_ns: Sequence[int] | np.ndarray,
        arbitration_id: Sequence[int] | np.ndarray,
        data: Sequence[bytes] | np.ndarray,
        is_extended: Sequence[bool] | np.ndarray | None = None,
        dlc: Sequence[int] | np.ndarray | None = None,
    ) -> FrameBatch:
        """A batch from per-frame sequences: times [ns], ids, payloads, extended flags and DLCs."""
        n = len(time_ns)
        if isinstance(data, np.ndarray) and data.ndim == 2:
            payload = data.astype(np.uint8)
            lengths = np.full(n, 8, np.uint8) if dlc is None else np.asarray(dlc, np.uint8)
        else:
            payload = np.zeros((n, 8), np.uint8)
            lengths = np.zeros(n, np.uint8)
            for row, raw in enumerate(data):
                payload[row, : len(raw)] = np.frombuffer(bytes(raw), np.uint8)
                lengths[row] = len(raw)
        ext = np.zeros(n, bool) if is_extended is None else np.asarray(is_extended, bool)
        return FrameBatch(
            np.asarray(time_ns, np.int64),
            np.asarray(arbitration_id, np.uint32),
            lengths,
            payload,
            ext,
        )

    @staticmethod
    def from_frames(frames: Sequence[CanFrame]) -> FrameBatch:
        """Frames in bus order; a frame not yet on the bus is stamped with its queued time."""
        n = len(frames)
        times = [f.bus_time_ns if f.bus_time_ns != NOT_SENT_NS else f.queued_time_ns
                 for f in frames]
        ids = [f.arbitration_id for f in frames]
        ext = [f.is_extended_id for f in frames]
        dlcs = [len(f.data) for f in frames]
        # One buffer of zero-padded payloads (classic CAN: at most 8 bytes, CanFrame checks).
        raw = b''.join([bytes(f.data).ljust(8, b'\0') for f in frames])
        batch = FrameBatch(
            np.array(times, np.int64),
            np.array(ids, np.uint32),
            np.array(dlcs, np.uint8),
            np.frombuffer(raw, np.uint8).reshape(n, 8).copy(),
            np.array(ext, bool),
        )
        keys = [i | EXTENDED_KEY_BIT if e else i for i, e in zip(ids, ext, strict=True)]
        batch.__dict__['py_columns'] = (times, keys, dlcs, raw)  # as the property computes it
        return batch

    @staticmethod
    def from_messages(
        messages: Iterable[can.Message], errors: dict[str, int] | None = None
    ) -> FrameBatch:
        """python-can messages; invalid ones are skipped and counted per reason in ``errors``."""
        times: list[int] = []
        ids: list[int] = []
        payloads: list[bytes] = []
        ext: list[bool] = []
        counts = errors if errors is not None else {}
        for msg in messages:
            reason = message_problem(msg)
            if reason:
                counts[reason] = counts.get(reason, 0) + 1
                continue
            times.append(round(float(msg.timestamp) * 1e9))
            ids.append(int(msg.arbitration_id))
            payloads.append(bytes(msg.data))
            ext.append(bool(msg.is_extended_id))
        return FrameBatch.from_arrays(times, ids, payloads, ext)


def message_problem(msg: can.Message) -> str:
    """Why a python-can message cannot be analysed as a classic data frame ('' if it can)."""
    if msg.is_error_frame:
        return 'error_frame'
    if msg.is_remote_frame:
        return 'remote_frame'
    if msg.is_fd or len(msg.data) > 8:
        return 'data_too_long'
    if msg.dlc != len(msg.data):
        return 'dlc_mismatch'
    limit = MAX_EXTENDED_ID if msg.is_extended_id else MAX_STANDARD_ID
    if not 0 <= msg.arbitration_id <= limit:
        return 'id_out_of_range'
    return ''


def previous_same_key(key: np.ndarray) -> np.ndarray:
    """Index of the previous frame with the same id key (-1 for the first one)."""
    order = np.argsort(key, kind='stable')
    sorted_key = key[order]
    prev = np.full(key.shape[0], -1, np.int64)
    same = sorted_key[1:] == sorted_key[:-1]
    prev[order[1:][same]] = order[:-1][same]
    return prev


def last_index_per_key(key: np.ndarray) -> np.ndarray:
    """Sorted indices of the last frame of every id key."""
    order = np.argsort(key, kind='stable')
    sorted_key = key[order]
    last = np.ones(key.shape[0], bool)
    last[:-1] = sorted_key[1:] != sorted_key[:-1]
    return np.sort(order[last])
