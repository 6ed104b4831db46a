"""Figures of a run, each answering one question, labelled with units (matplotlib, Agg)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_press(t, commanded, true_force, path: Path) -> Path:
    """Baseline press: commanded vs true contact force."""
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(t, commanded, "k--", label="commanded")
    ax.plot(t, true_force, label="true contact normal force (simulator)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("pen pressing force [N]")
    ax.set_title("Baseline press: UR5 pen on the whiteboard")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    return _save(fig, path)


def plot_force_estimation(demos, path: Path) -> Path:
    """Paper Fig. 3: true (simulator), observer estimate and Kalman-filtered pressing force,
    one panel per demonstration, with the estimate's error below."""
    fig, axes = plt.subplots(2, len(demos), figsize=(5 * len(demos), 5.5), squeeze=False,
                             sharex="col", gridspec_kw={"height_ratios": [3, 1]})
    for k, d in enumerate(demos):
        ax, err = axes[0, k], axes[1, k]
        raw = d.force_estimate @ d.board_normal
        ax.plot(d.t, d.true_pressing_force, color="k", lw=1.5, label="true (simulator)")
        ax.plot(d.t, raw, color="tab:orange", lw=0.8, alpha=0.8, label="momentum observer")
        ax.plot(d.t, d.pressing_force, color="tab:blue", lw=1.0, label="Kalman filtered")
        ax.set_title(f"{d.shape}, recording {d.recording}")
        ax.set_ylabel("pressing force [N]")
        ax.grid(alpha=0.3)
        c = np.asarray(d.in_contact, bool)
        e = np.where(c, d.pressing_force - d.true_pressing_force, np.nan)
        err.plot(d.t, e, color="tab:blue", lw=0.8)
        rms = np.sqrt(np.nanmean(e ** 2)) if c.any() else float("nan")
        err.set_ylabel("error [N]")
        err.set_xlabel("time [s]")
        err.set_title(f"filtered - true, RMS {rms:.3f} N over contact", fontsize=9)
        err.grid(alpha=0.3)
    axes[0, 0].legend(loc="lower center", fontsize=8)
    return _save(fig, path)
