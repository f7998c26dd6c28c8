"""FrameBatch.py_columns as from_frames fills it equals what the property computes from the
arrays (the per-frame IDS reads it instead of the arrays)."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from simdat_ids.detection.frames import FrameBatch
from simdat_vehicle.can.frame import MAX_EXTENDED_ID, MAX_STANDARD_ID, NOT_SENT_NS, CanFrame


@st.composite
def _frame(draw: st.DrawFn) -> CanFrame:
    ext = draw(st.booleans())
    can_id = draw(st.integers(0, MAX_EXTENDED_ID if ext else MAX_STANDARD_ID))
    data = draw(st.binary(min_size=0, max_size=8))
    queued = draw(st.integers(0, 1 << 50))
    sent = draw(st.one_of(st.just(NOT_SENT_NS), st.integers(queued, 1 << 52)))
    return CanFrame(can_id, data, ext, 'ecu', 0, queued, sent)


@settings(deadline=None, max_examples=200)
@given(st.lists(_frame(), max_size=40))
def test_from_frames_fills_the_columns_the_arrays_give(frames: list[CanFrame]) -> None:
    batch = FrameBatch.from_frames(frames)
    filled = batch.py_columns
    arrays = FrameBatch(batch.time_ns, batch.arbitration_id, batch.dlc, batch.data,
                        batch.is_extended)
    assert filled == arrays.py_columns
    assert all(type(v) is int for col in filled[:3] for v in col)
