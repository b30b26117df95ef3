"""The one writer of mrpm's HDF5 files: one chunked, compressed dataset per metric, with
config and seeds in attributes. Files are built in memory and written whole to a temporary
name and renamed, so a killed process never leaves a half-written file."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any, Mapping

import h5py
import numpy as np

from ..paths import atomic_write


def _chunk_rows(value: np.ndarray) -> int:
    """Rows per chunk: about 64 KiB of data, at most 4096 rows."""
    row_bytes = max(1, value.dtype.itemsize * int(np.prod(value.shape[1:], dtype=np.int64)))
    return max(1, min(4096, len(value), (64 << 10) // row_bytes))


def write_atomic_table(path: str | Path, columns: Mapping[str, np.ndarray],
                       attrs: Mapping[str, Any] | None = None, what: str = "the table"
                       ) -> Path:
    """Write equal-length columns (rows on the first axis) and attributes to ``path``
    (``what`` it holds is named if the write fails)."""
    path = Path(path)
    lengths = {len(np.asarray(v)) for v in columns.values()}
    if len(lengths) > 1:
        raise ValueError(f"columns have different lengths: {sorted(lengths)}")
    image = io.BytesIO()  # built in memory, then written as plain bytes: a failing write is
    with h5py.File(image, "w") as f:  # one OSError, not HDF5's errors from its destructors
        for key, value in (attrs or {}).items():
            f.attrs[key] = value
        for name, value in columns.items():
            value = np.asarray(value)
            chunked = {"chunks": (_chunk_rows(value), *value.shape[1:]), "compression": "gzip",
                       "compression_opts": 1} if len(value) else {}
            f.create_dataset(name, data=value, maxshape=(None, *value.shape[1:]), **chunked)
    with atomic_write(path, what) as tmp:
        tmp.write_bytes(image.getbuffer())
    return path


def read_table(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Every column and attribute of an mrpm HDF5 file."""
    with h5py.File(path, "r") as f:
        return {k: f[k][()] for k in f}, dict(f.attrs)
