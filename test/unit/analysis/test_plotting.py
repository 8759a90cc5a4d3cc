"""What a person reads on each plot: quantities with units, mode and parameter, a legend entry for every line."""
import numpy as np
import pytest

from robust_planner.analysis import plotting
from robust_planner.analysis.report import RecordedMove, plot_move


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions would write, instead of PNGs."""
    got = []
    monkeypatch.setattr(plotting, "_save", lambda fig, path: got.append(fig))
    return got


def _every_line_labelled(fig):
    for ax in fig.axes:
        for line in ax.get_lines():
            assert not line.get_label().startswith("_"), (ax.get_ylabel(), line.get_label())
        assert ax.get_legend() is not None, ax.get_ylabel()


def test_plan_plot_names_units_and_tf(figures, paper_iv):
    res = paper_iv["robust_constrained"]
    plotting.plot_plan(res.profile(), "unused.png", "flexible_joint: robust k, |u| <= 2.5, tf = 3.75 s")
    fig = figures[0]
    pos, eff = fig.axes
    assert pos.get_ylabel() == "position [rad]" and eff.get_ylabel() == "u [N m]"
    assert {"motor [rad]", "link [rad]", "tf = 3.75 s"} <= {x.get_label() for x in pos.get_lines()}
    assert "robust k" in fig._suptitle.get_text()
    _every_line_labelled(fig)


def test_sweep_plot_has_the_parameter_unit_energy_in_joules_and_the_mode(figures, fj):
    plotting.plot_sweep(plotting.param_label(fj, "k"), [0.7, 1.0, 1.3], {"plan.json, torque mode": [1e-4, 1e-9, 2e-4]},
                        "unused.png", title="flexible_joint: residual energy over k, torque mode")
    ax = figures[0].axes[0]
    assert ax.get_xlabel() == "k [N m/rad]" and ax.get_ylabel() == "residual energy E(tf) [J]"
    assert "torque mode" in ax.get_title()
    _every_line_labelled(figures[0])


def test_residuals_plot_labels_both_axes_and_the_band(figures, fj):
    plotting.plot_residuals((plotting.param_label(fj, "k"), [0.7, 1.3]), {"ZV, 3.1 s": [1e-3, 1e-3]},
                            {"ZV, 3.1 s": [1e-2, 1e-2]}, "unused.png", "fj, position mode, equal duration",
                            band=(0.8, 1.2), unit="rad")
    energy, p2p = figures[0].axes
    assert energy.get_ylabel().endswith("[J]") and p2p.get_ylabel().endswith("[rad]")
    assert p2p.get_xlabel() == "k [N m/rad]"


def test_report_plot_ends_at_the_settle_window_and_names_mode_and_units(figures):
    t = np.arange(0.0, 30.0, 0.01)  # the bag goes on past the window (the next move's reset at 20 s)
    q = np.where(t < 20.0, 0.0, 0.1)[:, None] * np.ones((1, 2))
    mv = RecordedMove(2, "robust k", 0, ["motor"], np.linspace(0, 3.75, 50), np.zeros((50, 1)), np.zeros(50),
                      measured={"t": t, "names": ["motor", "link"], "positions": q, "velocities": 0 * q,
                                "effort": 0 * q}, start=1.0, params={"k": 1.3},
                      plant_report={"mode": "torque"})
    plot_move(mv, "unused.png", settle=10.0)
    fig = figures[0]
    pos, eff, res = fig.axes
    assert "move 2: robust k" in pos.get_title() and "torque mode" in pos.get_title() and "k = 1.3" in pos.get_title()
    assert pos.get_ylabel() == "position [rad]" and eff.get_ylabel() == "u [N m]" and res.get_ylabel().endswith("[rad]")
    measured = [x for x in pos.get_lines() if "measured" in x.get_label()]
    assert measured and max(x.get_xdata().max() for x in measured) <= 3.75 + 10.0 + 1e-9  # no reset shown
    assert any(x.get_label() == "tf = 3.750 s" for x in pos.get_lines())
    _every_line_labelled(fig)
