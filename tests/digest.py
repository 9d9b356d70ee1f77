"""A digest of a dataset's rows: every column's values, bit for bit, in walker order."""

import hashlib

import numpy as np
import pandas as pd

BASELINE_COLUMNS = (
    "walker_id force_N onset_phase push_duration_s phi_m_rad phi_m_over_pi window_s model "
    "onset_s outcome t_fall_s recovered recovery_time_s distance_m mean_speed_mps n_steps "
    "step_period_s knee_at_bsp_mean_rad knee_at_bsp_last_rad min_hip_height_m t_end_s"
).split()  # the columns a dataset had at commit d1a7bec


def rows_digest(df: pd.DataFrame, columns: list[str] | None = None) -> str:
    """sha256 over the column names and each column's raw values (floats by their bits);
    `columns` restricts it (to compare with a dataset that had fewer columns)."""
    df = df.sort_values("walker_id", kind="stable").reset_index(drop=True)
    df = df[columns] if columns is not None else df
    h = hashlib.sha256()
    for c in df.columns:
        h.update(c.encode() + b"\0")
        v = df[c]
        if pd.api.types.is_numeric_dtype(v.dtype) or pd.api.types.is_bool_dtype(v.dtype):
            h.update(v.dtype.str.encode() + np.ascontiguousarray(v.to_numpy()).tobytes())
        else:  # strings, categories
            h.update("\0".join(v.astype(str)).encode())
    return h.hexdigest()
