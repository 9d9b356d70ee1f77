"""A digest of a dataset's rows: every column's values, bit for bit, in walker order."""

import hashlib

import numpy as np
import pandas as pd


def rows_digest(df: pd.DataFrame) -> str:
    """sha256 over the column names and each column's raw values (floats by their bits)."""
    df = df.sort_values("walker_id", kind="stable").reset_index(drop=True)
    h = hashlib.sha256()
    for c in df.columns:
        h.update(c.encode() + b"\0")
        v = df[c]
        if pd.api.types.is_numeric_dtype(v.dtype) or pd.api.types.is_bool_dtype(v.dtype):
            h.update(v.dtype.str.encode() + np.ascontiguousarray(v.to_numpy()).tobytes())
        else:  # strings, categories
            h.update("\0".join(v.astype(str)).encode())
    return h.hexdigest()
