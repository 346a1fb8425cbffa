"""Figures drawn with matplotlib (no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def cable_shapes(time: np.ndarray, tow: np.ndarray, masses: np.ndarray, path: str | Path,
                 title: str, every_s: float = 2.0, terrain: tuple[np.ndarray, np.ndarray] | None = None,
                 targets: list[tuple[float, float]] | None = None) -> Path:
    """Cable shape (tow point and masses, ground frame) at regular instants, with the
    tip's path. tow: (T, 2) tow point x, h; masses: (T, n, 2)."""
    fig, ax = plt.subplots(figsize=(10, 5))
    picks = np.unique(np.searchsorted(time, np.arange(time[0], time[-1] + 1e-9, every_s)).clip(0, len(time) - 1))
    for k in picks:
        xs = np.concatenate([[tow[k, 0]], masses[k, :, 0]])
        hs = np.concatenate([[tow[k, 1]], masses[k, :, 1]])
        ax.plot(xs, hs, "-o", color="tab:blue", lw=0.8, ms=2, alpha=0.7)
    ax.plot(masses[:, -1, 0], masses[:, -1, 1], "--", color="tab:red", lw=1, label="tip path")
    if terrain is not None:
        ax.fill_between(terrain[0], terrain[1], -5, color="0.8", label="terrain")
    for i, (x, h) in enumerate(targets or []):
        ax.plot([x], [h], "kx", ms=8, mew=2, label="targets" if i == 0 else None)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("h (m)")
    ax.set_title(title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
