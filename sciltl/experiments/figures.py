"""The paper's Figure 1 from a synthesis experiment: steps of the successful (accepted) runs, and
‖b‖∞ over time."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from sciltl.errors import SciltlError
from sciltl.experiments.episodes import EpisodeResult
from sciltl.experiments.stats import binf_curve
from sciltl.runtime.product import ACCEPTED


def plot_figure1(results: list[EpisodeResult], path: str | Path, title: str = "") -> None:
    """Left: histogram of the steps of successful runs. Right: mean ‖b‖∞ over time over the
    successful runs, each held at its value once above 0.9 (as in the paper)."""
    try:
        # Lazy: matplotlib takes a second to import and only --plot needs it.
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SciltlError("--plot needs matplotlib: pip install 'sciltl[plot]'") from None
    steps = [r.steps for r in results if r.outcome == ACCEPTED]
    curve = binf_curve(results, 0.9)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.4))
    if steps:
        bins = np.arange(0, max(steps) + 6, 5)
        ax1.hist(steps, bins=bins, color="#4c72b0", edgecolor="white")
        ax1.axvline(float(np.mean(steps)), color="#c44e52", ls="--",
                    label=f"mean {np.mean(steps):.1f}")
        ax1.legend(frameon=False)
    ax1.set_xlabel("steps to success")
    ax1.set_ylabel("runs")
    ax1.set_title(f"{len(steps)} of {len(results)} runs successful", fontsize=10)
    if curve.size:
        ax2.plot(np.arange(curve.size), curve, color="#4c72b0")
    ax2.axhline(0.9, color="grey", ls=":", lw=1)
    ax2.set_xlabel("time step")
    ax2.set_ylabel(r"mean $\|b\|_\infty$ (successful runs)")
    ax2.set_ylim(0, 1.02)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=150)
    except OSError as e:
        raise SciltlError(f"cannot write {path}: {e.strerror}") from None
    finally:
        plt.close(fig)
