"""PNG plots of plans and evaluations (matplotlib, Agg backend, no display needed)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import PlanFileError

__all__ = ["plot_plan", "plot_sweep"]


def _plt():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> None:  # type: ignore[no-untyped-def]
    path = Path(path)
    if not path.parent.is_dir():
        raise PlanFileError(f"{path}: folder {path.parent} does not exist")
    tmp = path.with_name(f".{path.name}.tmp.png")
    try:
        fig.savefig(tmp, dpi=110)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise PlanFileError(f"{path}: cannot write plot: {exc.strerror or exc}") from None


def plot_plan(profile, path: str | Path, title: str = "") -> None:  # type: ignore[no-untyped-def]
    """Joint positions and the effort input against time."""
    plt = _plt()
    model = profile.model
    t = profile.t
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for j in model.joints:
        ax1.plot(t, profile.states[:, model.state_index(j.position)], label=j.name)
    ax1.set_ylabel("position")
    ax1.legend()
    ax1.grid(True, alpha=0.3)
    ax2.plot(t, profile.inputs[:, model.effort_index], color="C3")
    ax2.set_ylabel(f"{model.effort_input} [{model.input_units[model.effort_index]}]")
    ax2.set_xlabel("t [s]")
    ax2.grid(True, alpha=0.3)
    fig.suptitle(title or f"{model.name} plan, tf = {profile.duration:g} s")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_sweep(param: str, values: Sequence[float] | np.ndarray, curves: dict[str, Sequence[float]],
               path: str | Path, ylabel: str = "residual energy") -> None:
    """Residual metric against a parameter, log scale, one curve per plan."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, ys in curves.items():
        ax.semilogy(values, np.maximum(np.asarray(ys, dtype=float), 1e-300), marker=".", label=label)
    ax.set_xlabel(param)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
