"""MATLAB ``.mat``: v5 through SciPy, v7.3 (HDF5) through h5py; read and written whole.

A log is one variable per column (column or row vectors, all of one length), or one struct
whose fields are the columns; cell arrays of text are text columns.  Written as v5, one
column vector per column (text as cell arrays).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from .base import LogFormat, LogFormatError, ReadOptions

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd

__all__ = ["FORMAT", "MatFormat", "write_mat"]

#: Bytes 512 to 520 of a v7.3 file: the HDF5 signature after MATLAB's 512-byte user block.
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _columns(items: dict[str, np.ndarray], path: Path) -> pd.DataFrame:
    import numpy as np
    import pandas as pd

    cols: dict[str, np.ndarray] = {}
    for name, v in items.items():
        v = np.asarray(v)
        if v.ndim > 2 or (v.ndim == 2 and min(v.shape) > 1):
            raise LogFormatError(
                f"{path}: variable {name!r} has shape {v.shape}: a log needs one vector per column"
            )
        v = v.reshape(-1)
        if v.dtype == object:  # a cell array of strings
            v = np.array([x.reshape(-1)[0] if np.size(x) else "" for x in v], dtype=object)
        cols[name] = v
    lengths = {k: len(v) for k, v in cols.items()}
    if len(set(lengths.values())) > 1:
        desc = ", ".join(f"{k}: {v}" for k, v in lengths.items())
        raise LogFormatError(
            f"{path}: variables have different lengths ({desc}): logged at different rates, "
            "resample them to one rate first"
        )
    return pd.DataFrame(cols)


def _read_v5(path: Path) -> dict[str, np.ndarray]:
    import scipy.io

    data = scipy.io.loadmat(path, squeeze_me=False, struct_as_record=True)
    items = {k: v for k, v in data.items() if not k.startswith("__")}
    if len(items) == 1:
        (v,) = items.values()
        if v.dtype.names:  # one struct: its fields are the columns
            return {f: v[f].reshape(-1)[0] for f in v.dtype.names}
    return items


def _read_v73(path: Path) -> dict[str, np.ndarray]:
    import h5py
    import numpy as np

    with h5py.File(path, "r") as f:
        nodes = {k: f[k] for k in f if not k.startswith("#")}
        if len(nodes) == 1 and isinstance(next(iter(nodes.values())), h5py.Group):
            nodes = dict(next(iter(nodes.values())).items())  # one struct
        return {k: np.asarray(v) for k, v in nodes.items() if isinstance(v, h5py.Dataset)}


def write_mat(df: pd.DataFrame, path: Path) -> None:
    """Write ``df`` as a MAT v5 file: one column vector per column (text as cell arrays)."""
    import numpy as np
    import pandas as pd
    import scipy.io

    data = {}
    for name in df.columns:
        col = df[name]
        data[str(name)] = (
            col.to_numpy(dtype=float, na_value=np.nan)
            if pd.api.types.is_numeric_dtype(col.dtype) and not pd.api.types.is_bool_dtype(col)
            else col.astype(str).to_numpy(dtype=object)
        )
    scipy.io.savemat(path, data, oned_as="column", do_compression=False)


class MatFormat(LogFormat):
    """MATLAB's MAT-file, v5 or v7.3."""

    name = "mat"
    extensions = (".mat",)
    writable = True
    chunked = False

    def read_chunks(
        self, path: Path, rows: int | None, options: ReadOptions
    ) -> Iterator[pd.DataFrame]:
        with open(path, "rb") as f:
            head = f.read(520)
        items = _read_v73(path) if head[512:520] == _HDF5_SIGNATURE else _read_v5(path)
        if not items:
            raise LogFormatError(f"{path}: no variables")
        yield _columns(items, path)

    def write(self, df: pd.DataFrame, path: Path) -> None:
        write_mat(df, path)


FORMAT = MatFormat()
