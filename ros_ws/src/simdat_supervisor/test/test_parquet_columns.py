"""column_array builds the arrays pa.array builds, and writing tables does not import pandas."""

from __future__ import annotations

import io
import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from simdat_supervisor.recording.parquet_writer import PARQUET_OPTIONS, column_array

_RNG = np.random.default_rng(11)
_N = 5000
COLUMNS: dict[str, tuple[pa.DataType, list[object]]] = {
    'u64': (pa.uint64(), [int(v) for v in _RNG.integers(0, 2 ** 63, _N)] + [2 ** 64 - 1]),
    'i64': (pa.int64(), [int(v) for v in _RNG.integers(-2 ** 62, 2 ** 62, _N)]),
    'u32': (pa.uint32(), [int(v) for v in _RNG.integers(0, 2 ** 32, _N)]),
    'i32': (pa.int32(), [int(v) for v in _RNG.integers(-2 ** 31, 2 ** 31, _N)]),
    'u8': (pa.uint8(), [int(v) for v in _RNG.integers(0, 256, _N)] + [np.uint8(7)]),
    'f64': (pa.float64(), [float(v) for v in _RNG.normal(0, 1e6, _N)]
            + [0.0, -0.0, float('inf'), float('nan'), 3, np.float64(2.5)]),
    # float64 values rounded to float32: ties, subnormals, overflow to inf
    'f32': (pa.float32(), [float(v) for v in _RNG.normal(0, 1e3, _N)]
            + [1.0 + 2 ** -24, 1e-45, 3.5e38, -1e39, 0.1]),
    'bool': (pa.bool_(), [bool(v) for v in _RNG.integers(0, 2, _N + 3)]),
    'str': (pa.string(), [str(v) for v in _RNG.integers(0, 10 ** 6, _N)] + ['', 'ümlaut']),
    'bin': (pa.binary(), [_RNG.bytes(int(k)) for k in _RNG.integers(0, 9, _N)] + [b'']),
}


@pytest.mark.parametrize('name', sorted(COLUMNS))
def test_column_array_equals_pa_array(name: str) -> None:
    kind, values = COLUMNS[name]
    ours, reference = column_array(values, kind), pa.array(values, type=kind)
    assert ours.type == reference.type and len(ours) == len(reference)
    assert ours.null_count == 0
    assert ours.to_pylist() == reference.to_pylist() or name == 'f64'  # NaN != NaN
    assert ours.equals(reference) or name == 'f64'
    np.testing.assert_array_equal(np.asarray(ours.to_numpy(zero_copy_only=False)),
                                  np.asarray(reference.to_numpy(zero_copy_only=False)))


def _parquet(arrays: list[pa.Array]) -> bytes:
    schema = pa.schema([pa.field(name, COLUMNS[name][0], nullable=False)
                        for name in sorted(COLUMNS)])
    table = pa.Table.from_arrays(arrays, schema=schema)
    out = io.BytesIO()
    with pq.ParquetWriter(out, schema, use_dictionary=['str'], **PARQUET_OPTIONS) as writer:
        writer.write_table(table, row_group_size=len(table))
    return out.getvalue()


def test_parquet_bytes_equal_those_of_pa_array() -> None:
    size = min(len(values) for _, values in COLUMNS.values())
    ours = [column_array(COLUMNS[name][1][:size], COLUMNS[name][0]) for name in sorted(COLUMNS)]
    reference = [pa.array(COLUMNS[name][1][:size], type=COLUMNS[name][0])
                 for name in sorted(COLUMNS)]
    assert _parquet(ours) == _parquet(reference)


@pytest.mark.parametrize('kind, values', [
    (pa.uint8(), [1, 300]), (pa.uint64(), [-1]), (pa.uint32(), [1.5]), (pa.int32(), [True]),
    (pa.float64(), ['1.0']), (pa.float64(), [None]), (pa.float64(), [True]),
    (pa.bool_(), [1]), (pa.string(), [b'x']), (pa.binary(), [bytearray(b'x')])])
def test_odd_values_fare_as_with_pa_array(kind: pa.DataType, values: list[object]) -> None:
    """A value of another type than the column's: the same array, or the same refusal."""
    def outcome(build: object) -> object:
        try:
            return build(values, type=kind) if build is pa.array else column_array(values, kind)
        except (pa.ArrowException, TypeError, ValueError, OverflowError) as err:
            return type(err)

    ours, reference = outcome(column_array), outcome(pa.array)
    if isinstance(reference, pa.Array):
        assert isinstance(ours, pa.Array) and ours.equals(reference)
    else:   # refused both ways (OverflowError here where Arrow says ArrowInvalid)
        assert isinstance(ours, type) and issubclass(ours, Exception)


def test_writing_a_run_table_imports_no_pandas(tmp_path: object) -> None:
    script = (
        'import sys\n'
        'from pathlib import Path\n'
        'from simdat_supervisor.recording.tables import CAN_FRAMES, GROUND_TRUTH\n'
        'from simdat_supervisor.recording.parquet_writer import ParquetTable\n'
        f'folder = Path({str(tmp_path)!r})\n'
        "frames = ParquetTable(folder / 'f.parquet', CAN_FRAMES, row_group_rows=4)\n"
        "world = ParquetTable(folder / 'w.parquet', GROUND_TRUTH, row_group_rows=4)\n"
        'for k in range(10):\n'
        "    frames.append((k, k, k * 10, k, k * 9, 0x123, False, 2, b'ab'))\n"
        '    world.append((k, k * 20) + (1.5,) * 4 + (True,) + (2.5,) * 4)\n'
        'frames.close()\n'
        'world.close()\n'
        "print('pandas' in sys.modules)\n")
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == 'False'
