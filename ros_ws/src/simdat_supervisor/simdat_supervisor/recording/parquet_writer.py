"""A streaming Parquet table: rows buffered per column, written in fixed-size row groups.

Memory is bounded by one row group per table. Bytes depend only on the rows: every writer
option that shapes the file is pinned here (Snappy, no dictionary except for string columns,
statistics on, format 2.6, data page v1, no page index); pyarrow writes its own version as
``created_by`` (recorded in the manifest), never a time, host or path.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from simdat_supervisor.errors import RecordingError

ROW_GROUP_ROWS = 16_384
PARQUET_OPTIONS: dict[str, Any] = {
    'compression': 'snappy', 'version': '2.6', 'data_page_version': '1.0',
    'write_statistics': True, 'write_page_index': False, 'store_schema': True,
    'data_page_size': 1 << 20, 'write_batch_size': 1024, 'use_byte_stream_split': False,
    'use_compliant_nested_type': True,
}


_NUMPY_TYPES: dict[pa.DataType, type[np.generic]] = {
    pa.uint64(): np.uint64, pa.int64(): np.int64, pa.uint32(): np.uint32, pa.int32(): np.int32,
    pa.uint16(): np.uint16, pa.int16(): np.int16, pa.uint8(): np.uint8, pa.int8(): np.int8,
    pa.float64(): np.float64, pa.float32(): np.float32}
_OFFSET_MAX = 2 ** 31 - 1   # binary / string columns have int32 offsets
# Python types np.fromiter converts exactly as pa.array does: (integer columns (not bool: Arrow
# refuses it there), float columns). Anything else (None, str, a float in an integer column)
# takes pa.array, with what it does with them.
_NUMBERS: tuple[tuple[type, ...], tuple[type, ...]] = (
    (int, np.integer), (float, int, np.floating, np.integer))


def column_array(values: Sequence[Any], kind: pa.DataType) -> pa.Array:
    """The Arrow array of one column of Python values, built from buffers.

    ``pa.array`` asks pyarrow's pandas shim whether the input is a pandas object, and that
    imports pandas: ~50 MiB of resident memory at a run's first row group (issue 14). This
    builds the same array (same values, no validity bitmap: every column is non-nullable)
    from numpy buffers: numbers through ``np.fromiter`` (a value the type cannot hold raises
    as ``pa.array`` would; a float32 column rounds each float64 to nearest, as Arrow does),
    booleans bit-packed LSB first, binary and UTF-8 string columns as int32 offsets + data.
    A column type not listed here, or a value of another Python type than the column's
    (None, a str in a number column...), goes through ``pa.array`` with its checks.
    """
    n = len(values)
    dtype = _NUMPY_TYPES.get(kind)
    python_types = set(map(type, values))
    floating = dtype is not None and np.issubdtype(dtype, np.floating)
    if dtype is not None and all(issubclass(t, _NUMBERS[floating]) and (floating or t is not bool)
                                 for t in python_types):
        with np.errstate(over='ignore'):   # a float32 column: beyond its range is inf, silently
            column = np.fromiter(values, dtype, n)
        return pa.Array.from_buffers(kind, n, [None, pa.py_buffer(column)])
    if kind == pa.bool_() and python_types <= {bool, np.bool_}:
        bits = np.packbits(np.fromiter(values, np.bool_, n), bitorder='little')
        return pa.Array.from_buffers(kind, n, [None, pa.py_buffer(bits)])
    if ((kind == pa.string() and python_types <= {str})
            or (kind == pa.binary() and python_types <= {bytes})):
        items = [v.encode() for v in values] if kind == pa.string() else [bytes(v) for v in values]
        offsets = np.zeros(n + 1, np.int64)
        np.cumsum(np.fromiter(map(len, items), np.int64, n), out=offsets[1:])
        if offsets[-1] <= _OFFSET_MAX:
            return pa.Array.from_buffers(kind, n, [None, pa.py_buffer(offsets.astype(np.int32)),
                                                   pa.py_buffer(b''.join(items))])
    return pa.array(values, type=kind)


@dataclass(frozen=True, slots=True)
class Column:
    """One Parquet column: name, Arrow type, unit and description (kept in the field metadata)."""
    name: str
    type: pa.DataType
    unit: str            # SI unit, '1' for counts and flags, '' for identifiers and text
    description: str

    def field(self) -> pa.Field:
        """The Arrow field, non-nullable, with unit and description metadata."""
        return pa.field(self.name, self.type, nullable=False,
                        metadata={'unit': self.unit, 'description': self.description})


@dataclass(frozen=True, slots=True)
class TableSpec:
    """A table: its name, whether it holds ground truth or perceived data, and its columns."""
    name: str
    kind: str            # 'ground_truth' or 'perceived' / 'observed': never mixed in a table
    description: str
    columns: tuple[Column, ...]

    def schema(self) -> pa.Schema:
        """The Arrow schema, units in its metadata."""
        units = ','.join(f'{c.name}={c.unit}' for c in self.columns)
        return pa.schema([c.field() for c in self.columns],
                         metadata={'simdat.table': self.name, 'simdat.kind': self.kind,
                                   'simdat.description': self.description,
                                   'simdat.units': units})


class ParquetTable:
    """Append rows (tuples in column order); ``close`` writes the last row group and footer."""

    def __init__(self, path: Path, spec: TableSpec, row_group_rows: int = ROW_GROUP_ROWS) -> None:
        self.path = path
        self.spec = spec
        self.rows = 0
        self._schema = spec.schema()
        self._row_group_rows = row_group_rows
        self._pending: list[tuple[Any, ...]] = []
        strings = [c.name for c in spec.columns if c.type == pa.string()]
        try:
            self._writer = pq.ParquetWriter(path, self._schema, use_dictionary=strings,
                                            **PARQUET_OPTIONS)
        except (OSError, pa.ArrowException) as err:
            raise RecordingError(f'{path}: cannot create the table: {err}') from err

    def append(self, row: tuple[Any, ...]) -> None:
        """Add one row; full row groups are written as they fill."""
        self._pending.append(row)
        if len(self._pending) >= self._row_group_rows:
            self._write_row_group()

    def extend(self, rows: list[tuple[Any, ...]]) -> None:
        """Add rows in order; row groups end at the same rows as ``append`` one by one."""
        pending = self._pending
        room = self._row_group_rows - len(pending)
        if len(rows) < room:
            pending.extend(rows)
            return
        for row in rows:
            self.append(row)

    def _write_row_group(self) -> None:
        if not self._pending:
            return
        columns = list(zip(*self._pending, strict=True))
        try:
            arrays = [column_array(values, c.type)
                      for values, c in zip(columns, self.spec.columns, strict=True)]
            self._writer.write_table(pa.Table.from_arrays(arrays, schema=self._schema),
                                     row_group_size=len(self._pending))
        except (OSError, pa.ArrowException) as err:
            raise RecordingError(f'{self.path}: cannot write: {err}') from err
        except (TypeError, ValueError, OverflowError) as err:   # a value its column cannot hold
            raise RecordingError(f'{self.path}: cannot write a row: {err}') from err
        self.rows += len(self._pending)
        self._pending = []

    def close(self) -> None:
        """Write the last row group and the footer (RecordingError naming the file)."""
        try:
            self._write_row_group()
        finally:
            try:
                self._writer.close()
            except (OSError, pa.ArrowException) as err:
                raise RecordingError(f'{self.path}: cannot write: {err}') from err
