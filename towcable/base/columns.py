"""Time series as numpy structured arrays (one named float column per variable, "time"
among them) and as the JSON-shaped dict of lists that results' to_dict keep."""

from __future__ import annotations

import numpy as np


def to_columns(series: np.ndarray) -> dict[str, list[float]]:
    return {name: series[name].tolist() for name in series.dtype.names}


def from_columns(columns: dict[str, list[float]]) -> np.ndarray:
    names = list(columns)
    series = np.zeros(len(columns[names[0]]) if names else 0, dtype=[(name, float) for name in names])
    for name in names:
        series[name] = columns[name]
    return series
