"""The figures: matplotlib Figure objects drawn without pyplot, holding the runs' data,
written atomically in the format their path names."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from pdg_pin import simulate, tune
from pdg_pin.analysis.figures import (
    bars_figure,
    positions_figure,
    run_figure,
    save_figure,
    torques_figure,
)
from pdg_pin.exceptions import InputError

#: A short run: the figures depend on the data's shape, not on its length.
DURATION = 0.3


@pytest.fixture(scope="module")
def runs(planar2, b2):
    qd = [1.0, 0.5]
    return {
        f"Method {k}": simulate(planar2, tune(planar2, k, bounds=b2, **options), qd=qd, duration=DURATION)
        for k, options in ((3, {}), (4, {"alpha": 1.2}))
    }


def test_figures_are_objects_of_the_object_oriented_api_and_leave_pyplot_alone(tmp_path):
    """In a fresh interpreter: drawing and saving every kind imports no pyplot and
    leaves matplotlib's backend as it was (nothing chosen, nothing forced)."""
    code = f"""
import sys, matplotlib
before = matplotlib.rcParams._get_backend_or_none()
from matplotlib.figure import Figure
from pdg_pin import load_robot, simulate, tune
from pdg_pin.analysis.figures import bars_figure, positions_figure, run_figure, save_figure, torques_figure
robot = load_robot("planar2")
run = simulate(robot, tune(robot, 2, kd=[3.0, 2.0]), qd=[1.0, 0.5], duration=0.1)
figures = [positions_figure({{"a": run}}, title="p"), torques_figure({{"a": run}}, title="t"),
           bars_figure({{"a": 1.0}}, title="b", ylabel="y"), run_figure(run, title="r")]
assert all(type(f) is Figure for f in figures)
save_figure(figures[0], r"{tmp_path / "p.png"}")
print("matplotlib.pyplot" in sys.modules, matplotlib.rcParams._get_backend_or_none() == before)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True"]


def test_positions_figure_plots_every_run_against_its_set_point(runs):
    fig = positions_figure(runs, title="planar2")
    axes = [ax for ax in fig.axes if ax.axison]
    assert len(axes) == 2  # one panel per joint
    first = next(iter(runs.values()))
    for i, ax in enumerate(axes):
        lines = ax.get_lines()
        assert [line.get_label() for line in lines] == [*runs, "q_d"]
        for line, run in zip(lines, runs.values()):
            np.testing.assert_array_equal(line.get_xdata(), run.t)
            np.testing.assert_array_equal(line.get_ydata(), run.x[:, i])
        np.testing.assert_array_equal(lines[-1].get_ydata(), [first.qd[i]] * 2)
    assert [text.get_text() for text in fig.texts] == ["planar2"]  # the suptitle


def test_torques_and_run_figures_plot_the_applied_torque(runs):
    run = next(iter(runs.values()))
    torques = torques_figure(runs, title="tau")
    np.testing.assert_array_equal(torques.axes[1].get_lines()[0].get_ydata(), run.tau[:, 1])
    single = run_figure(run, title="one run")
    q_axis, tau_axis = single.axes
    np.testing.assert_array_equal(q_axis.get_lines()[0].get_ydata(), run.x[:, 0])
    np.testing.assert_array_equal(tau_axis.get_lines()[1].get_ydata(), run.tau[:, 1])


def test_bars_figure_draws_one_bar_per_value():
    values = {"Method 1": 0.3, "Method 2": 0.1, "Method 3": 0.05}
    (ax,) = bars_figure(values, title="L2", ylabel="[rad]").axes
    np.testing.assert_allclose([bar.get_height() for bar in ax.patches], list(values.values()))
    assert [t.get_text() for t in ax.texts] == ["0.3", "0.1", "0.05"]


@pytest.mark.parametrize(("suffix", "magic"), [(".png", b"\x89PNG"), (".PDF", b"%PDF"), (".svg", b"<?xml")])
def test_save_figure_writes_the_format_of_the_suffix_atomically(tmp_path, suffix, magic):
    path = tmp_path / "deep" / f"fig{suffix}"
    assert save_figure(bars_figure({"a": 1.0}, title="t", ylabel="y"), path) == path
    assert path.read_bytes().startswith(magic)
    assert [p.name for p in path.parent.iterdir()] == [path.name]  # no temporary left


def test_save_figure_refuses_an_unknown_suffix_before_writing(tmp_path):
    with pytest.raises(InputError, match=r"\.png, \.pdf, \.svg"):
        save_figure(bars_figure({"a": 1.0}, title="t", ylabel="y"), tmp_path / "fig.jpeg")
    assert list(tmp_path.iterdir()) == []


def test_no_run_is_refused():
    with pytest.raises(InputError, match="no run"):
        positions_figure({}, title="nothing")
