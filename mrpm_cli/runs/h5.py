"""The one writer of mrpm's HDF5 files: one resizable, chunked dataset per metric."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import h5py
import numpy as np


class H5Table:
    """Rows of named metrics appended in blocks; ``attrs`` carry config and seeds.

    Columns are created on the first append from the arrays' dtypes and trailing shapes.
    ``flush`` after each block keeps the file readable if the process is killed.
    """

    def __init__(self, path: str | Path, attrs: Mapping[str, Any] | None = None,
                 mode: str = "w"):
        self.path = Path(path)
        self.file = h5py.File(self.path, mode)
        for key, value in (attrs or {}).items():
            self.file.attrs[key] = value

    def __len__(self) -> int:
        names = list(self.file.keys())
        return int(self.file[names[0]].shape[0]) if names else 0

    def append(self, columns: Mapping[str, np.ndarray]) -> None:
        rows = {len(np.asarray(v)) for v in columns.values()}
        if len(rows) != 1:
            raise ValueError(f"columns have different lengths: {sorted(rows)}")
        (n,) = rows
        for name, value in columns.items():
            value = np.asarray(value)
            if name not in self.file:
                self.file.create_dataset(name, shape=(0, *value.shape[1:]), dtype=value.dtype,
                                         maxshape=(None, *value.shape[1:]),
                                         chunks=(_chunk_rows(value), *value.shape[1:]),
                                         compression="gzip", compression_opts=1)
            ds = self.file[name]
            start = ds.shape[0]
            ds.resize(start + n, axis=0)
            ds[start:] = value
        self.file.flush()

    def truncate(self, rows: int) -> None:
        """Drop every row from ``rows`` on (resume redoes them)."""
        for name in self.file:
            ds = self.file[name]
            if ds.shape[0] > rows:
                ds.resize(rows, axis=0)
        self.file.flush()

    def close(self) -> None:
        self.file.close()

    def __enter__(self) -> "H5Table":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _chunk_rows(value: np.ndarray) -> int:
    """Rows per chunk: about 64 KiB of data, at most 4096 rows."""
    row_bytes = max(1, value.dtype.itemsize * int(np.prod(value.shape[1:], dtype=np.int64)))
    return max(1, min(4096, (64 << 10) // row_bytes))


def read_table(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Every column and attribute of an mrpm HDF5 file."""
    with h5py.File(path, "r") as f:
        return {k: f[k][()] for k in f}, dict(f.attrs)


def write_atomic_table(path: str | Path, columns: Mapping[str, np.ndarray],
                       attrs: Mapping[str, Any] | None = None) -> Path:
    """Write a whole table to a temporary name and rename it: never a half-written file."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with H5Table(tmp, attrs) as table:
        table.append(columns)
    os.replace(tmp, path)
    return path
