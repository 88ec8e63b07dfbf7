"""The accuracy-versus-threshold figure (the paper's `fig: stats`) as a PNG.

Left: correct / predicted-false against the false threshold (orange, as the paper); right:
correct / predicted-true against the true threshold (blue). The shaded band runs from the
Clopper–Pearson lower bound to the empirical accuracy; dashed lines mark the chosen f and t.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ORANGE, BLUE = "#ffa500", "#1f77b4"


def _series(vals: list[Any]) -> list[float]:
    return [float("nan") if v is None else float(v) for v in vals]


def frame_axes(ax: Any, side: str) -> None:
    """Labels, limits, grid and legend of one side's panel ("false" or "true")."""
    ax.set_xlabel(f"{side} threshold")
    ax.set_ylabel(f"correct / predicted {side}")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.grid(color="#b0b0b0", linewidth=0.4)
    ax.legend(fontsize=7, loc="lower left" if side == "true" else "lower right")


def plot_calibration(doc: dict[str, Any], out: Path, title: str = "") -> Path:
    """Draw the two accuracy curves of a calibration document into out (PNG)."""
    c = doc["curves"]
    g = c["threshold"]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4), dpi=100)
    for ax, key, low, color, side, thr in (
        (axes[0], "p_false", "p_false_lower", ORANGE, "false", doc["f"]),
        (axes[1], "p_true", "p_true_lower", BLUE, "true", doc["t"]),
    ):
        y, lo = _series(c[key]), _series(c[low])
        ax.fill_between(g, lo, y, color=color, alpha=0.2, linewidth=0,
                        label=f"{int(doc['confidence'] * 100)} % lower bound")
        ax.plot(g, y, color=color, marker="o", markersize=2.5, linewidth=1.2, label="empirical")
        ax.axvline(thr, color="k", linestyle="--", linewidth=0.8)
        p, pl = doc["p_t" if side == "true" else "p_f"], doc["p_t_lower" if side == "true" else "p_f_lower"]
        short = side[0]
        ax.set_title(f"Accuracy vs. {side.capitalize()} Threshold\n{short} = {thr:.2f}: "
                     f"p_{short} = {p:.4f} (lower {pl:.4f})", fontsize=9)
        frame_axes(ax, side)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
