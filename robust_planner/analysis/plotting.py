"""PNG plots of plans and evaluations (matplotlib, Agg backend, no display needed)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ..util.outputs import Outputs

__all__ = ["plot_plan", "plot_sweep", "plot_residuals", "plot_efforts", "joint_unit", "position_unit", "effort_label",
           "param_label", "ENERGY_LABEL"]

ENERGY_LABEL = "residual energy E(tf) [J]"
"""The residual metric's axis label: the model's declared energy (SI models: J)."""


def joint_unit(model, joint) -> str:
    """The unit of ``joint``'s position (the model's state unit)."""
    return model.state_units[model.state_index(joint.position)]


def position_unit(model) -> str:
    """The joints' common position unit, or ``rad / m``-style when they differ."""
    units = list(dict.fromkeys(joint_unit(model, j) for j in model.joints))
    return " / ".join(units)


def effort_label(model) -> str:
    """``u [N m]``: the effort input with its unit."""
    units = list(dict.fromkeys(model.input_units[i] for i in model.effort_indices))
    return f"{model.effort_label} [{' / '.join(units)}]"


def param_label(model, name: str) -> str:
    """``k [N m/rad]``: a model parameter with its unit."""
    return f"{name} [{model.param_units[model.param_names.index(name)]}]"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | Path) -> None:
    """Write ``fig`` as PNG atomically, through the one output writer (:class:`~robust_planner.util.outputs.Outputs`)."""
    out = Outputs()
    out.add(path, lambda tmp: fig.savefig(tmp, dpi=110))
    out.commit()


def plot_plan(profile, path: str | Path, title: str = "") -> None:
    """Joint positions and the effort input against time (model units), tf marked."""
    plt = _plt()
    model = profile.model
    t = profile.t
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for j in model.joints:
        ax1.plot(t, profile.states[:, model.state_index(j.position)], label=f"{j.name} [{joint_unit(model, j)}]")
    ax1.set_ylabel(f"position [{position_unit(model)}]")
    for k, (name, i) in enumerate(zip(model.effort_inputs, model.effort_indices)):
        ax2.plot(t, profile.inputs[:, i], color=f"C{3 + k}", label=f"{name} (planned effort)")
    ax2.set_ylabel(effort_label(model))
    ax2.set_xlabel("t [s]")
    for ax in (ax1, ax2):
        ax.axvline(profile.duration, color="0.5", lw=0.8, ls=":", label=f"tf = {profile.duration:g} s")
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or f"{model.name} plan, tf = {profile.duration:g} s")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_sweep(param: str, values: Sequence[float] | np.ndarray, curves: dict[str, Sequence[float]],
               path: str | Path, ylabel: str = ENERGY_LABEL, title: str = "") -> None:
    """Residual metric against a parameter (``param``: its axis label, with the unit), log scale, one curve
    per plan; ``title`` says the plan and the execution mode."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, ys in curves.items():
        ax.semilogy(values, np.maximum(np.asarray(ys, dtype=float), 1e-300), marker=".", label=label)
    ax.set_xlabel(param)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_residuals(axis: tuple[str, Sequence[float] | np.ndarray], energy: dict[str, Sequence[float]],
                   p2p: dict[str, Sequence[float]], path: str | Path, title: str = "",
                   band: tuple[float, float] | None = None, unit: str = "rad") -> None:
    """Residual energy [J] and the largest joint's peak-to-peak vibration [``unit``] against a parameter,
    log scale, one curve per command; the band is shaded. ``axis`` is (the parameter's label with its unit,
    its values, shape (N,))."""
    param, values = axis
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7.5, 7))
    for i, label in enumerate(energy):
        style = dict(marker=".", label=label, color=f"C{i}")
        ax1.semilogy(values, np.maximum(np.asarray(energy[label], dtype=float), 1e-300), **style)
        ax2.semilogy(values, np.maximum(np.asarray(p2p[label], dtype=float), 1e-300), **style)
    for ax, lab in ((ax1, ENERGY_LABEL), (ax2, f"largest peak-to-peak residual [{unit}]")):
        if band:
            ax.axvspan(*band, color="0.9", zorder=0, label="the range the shapers are designed for")
        ax.set_ylabel(lab)
        ax.grid(True, which="both", alpha=0.3)
    ax2.set_xlabel(param)
    ax1.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_efforts(traces: dict[str, tuple[np.ndarray, np.ndarray]], path: str | Path, ylabel: str = "effort",
                 title: str = "", names: list[str] | None = None) -> None:
    """Effort against time, one curve per command (and per effort input, ``names``, when ``u`` has columns)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4))
    for k, (label, (t, u)) in enumerate(traces.items()):
        if np.ndim(u) == 1:
            ax.plot(t, u, label=label)
            continue
        for i, name in enumerate(names or [str(i) for i in range(np.shape(u)[1])]):  # one style per input
            ax.plot(t, u[:, i], color=f"C{k % 10}", ls=["-", "--", ":", "-."][i % 4], label=f"{label}: {name}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
