"""Sweeps (pdg_pin.sweeps, ``pdg sweep``): the perturbed plant against a hand-derived model,
the static prediction against an independent solve, the same results on 1 and 2 workers,
on Dask and in any completion order, divergence as a result, and the command's errors."""

from __future__ import annotations

import concurrent.futures
import json
import math
import pickle
import threading

import numpy as np
import pinocchio as pin
import pytest
from planar_analytic import PLANAR2, POINT_INERTIA, PlanarArm
from scipy.optimize import fsolve

from pdg_pin import Method3, Method4, simulate, tune
from pdg_pin.exceptions import InputError, ModelError
from pdg_pin.sweeps import (
    PARAMETERS,
    SweepResult,
    grid,
    parse_param,
    parse_params,
    perturbed_model,
    static_error,
    sweep,
    sweep_figure,
    write_sweep,
)
from pdg_pin.sweeps.cells import Task, nominal_robot, run_cell, urdf_digest
from pdg_pin.sweeps.files import csv_text

#: planar2's set point of Table 3, the task of the small sweeps here.
QD2 = (math.pi / 3, math.pi / 4)
#: Seconds per cell of the small sweeps: the transient is not over, but every metric
#: is defined, and 50 cells stay well under a second of CPU.
SHORT = 0.5
#: 10 x 5 = 50 cells, the size of the 1- vs 2-worker comparison.
SMALL_GRID = {"alpha": np.linspace(1.1, 3.0, 10).tolist(), "mass_scale": [0.8, 0.9, 1.0, 1.1, 1.2]}


# ----------------------------------------------------------------------------- parameters


def test_parse_param_forms():
    assert parse_param("mass_scale=0.8:1.2:5") == ("mass_scale", (0.8, 0.9, 1.0, 1.1, 1.2))
    assert parse_param("payload=0.5") == ("payload", (0.5,))
    assert parse_param("alpha=2:2:1") == ("alpha", (2.0,))
    _, values = parse_param("gravity_scale=1.2:0.8:3")  # descending is kept as given
    assert values == pytest.approx((1.2, 1.0, 0.8))


@pytest.mark.parametrize(
    ("spec", "says"),
    [
        ("mass_scale", "is not a parameter range"),
        ("mass=0.8:1.2:3", "did you mean mass_scale"),
        ("mass_scale=0.8:1.2", "2 ':'-separated fields"),
        ("mass_scale=a:1.2:3", "START and STOP must be numbers"),
        ("mass_scale=0.8:1.2:2.5", "COUNT must be a whole number"),
        ("mass_scale=0.8:1.2:0", "COUNT must be a whole number"),
        ("mass_scale=0.8:1.2:1", "one value cannot span"),
        ("mass_scale=0:1.2:3", "must be finite and >= 1e-06 and <= 1e"),
        ("payload=-1:1:3", "must be finite and >= 0"),
        ("alpha=nan", "must be finite"),
        ("kp_scale=1:2:10000000", "above the limit"),
    ],
)
def test_parse_param_refuses(spec, says):
    with pytest.raises(InputError, match=says) as info:
        parse_param(spec)
    assert info.value.parameter == "params"
    assert "\n" not in str(info.value)


def test_grid_is_c_order_and_checked():
    g = grid({"alpha": [1.0, 2.0], "payload": [0.0, 0.5, 1.0]})
    assert g.shape == (2, 3) and g.size == 6
    assert g.cells().tolist() == [[1, 0], [1, 0.5], [1, 1], [2, 0], [2, 0.5], [2, 1]]
    with pytest.raises(InputError, match="given twice"):
        parse_params(["alpha=1", "alpha=2"])
    with pytest.raises(InputError, match="is empty"):
        grid({})
    with pytest.raises(InputError, match="above the limit"):
        grid({"alpha": np.ones(1001), "kp_scale": np.ones(1001)})
    assert set(PARAMETERS) >= {"alpha", "mass_scale", "payload", "gravity_scale", "kp_scale"}


# ----------------------------------------------------------------------------- the plant


def _analytic_plant(*, mass_scale=1.0, payload=0.0, gravity_scale=1.0) -> PlanarArm:
    """planar2 by hand: the masses scaled, a payload at link2's frame (joint 2's origin,
    where link 1's point mass sits), gravity scaled."""
    masses = np.array(PLANAR2["masses"]) * mass_scale
    masses[0] += payload
    return PlanarArm(PLANAR2["lengths"], masses, inertia=POINT_INERTIA * mass_scale, g=9.81 * gravity_scale)


@pytest.mark.parametrize(
    "change",
    [
        {"mass_scale": 1.3},
        {"payload": 0.4},
        {"gravity_scale": 0.9},
        {"mass_scale": 0.7, "payload": 0.25, "gravity_scale": 1.1},
    ],
)
def test_perturbed_model_matches_a_hand_derived_arm(planar2, change):
    plant = perturbed_model(planar2.model, **change)
    data = plant.createData()
    arm = _analytic_plant(**change)
    rng = np.random.default_rng(0)
    for q in rng.uniform(-math.pi, math.pi, (20, 2)):
        # 1e-12: rounding of sums of ~1 N m terms; a wrong mass or lever is >= 1e-3 off
        np.testing.assert_allclose(pin.computeGeneralizedGravity(plant, data, q), arm.gravity(q), atol=1e-12)
        np.testing.assert_allclose(pin.crba(plant, data, q), arm.mass_matrix(q), atol=1e-12)
    nominal = pin.computeGeneralizedGravity(planar2.model, planar2.data, np.zeros(2))
    np.testing.assert_allclose(nominal, PlanarArm(PLANAR2["lengths"], PLANAR2["masses"]).gravity(np.zeros(2)))


def test_payload_frame_is_checked(planar2):
    with pytest.raises(InputError, match="not a frame"):
        perturbed_model(planar2.model, payload=1.0, frame="gripper")


def test_static_error_against_an_independent_solve(planar2, b2):
    gains = tune(planar2, 4, bounds=b2, alpha=1.5)
    arm_model = PlanarArm(PLANAR2["lengths"], PLANAR2["masses"])
    for change in ({"mass_scale": 1.2}, {"payload": 0.3}, {"gravity_scale": 0.8}):
        plant = _analytic_plant(**change)

        def residual(e, plant=plant):
            q = np.array(QD2) - e
            return gains.kp * e - (plant.gravity(q) - arm_model.gravity(q))

        expected = fsolve(residual, np.zeros(2), xtol=1e-12)  # relative: ~1e-14 rad here
        got = static_error(perturbed_model(planar2.model, **change), planar2.model, gains.kp, np.array(QD2))
        np.testing.assert_allclose(got, expected, atol=1e-12)  # both solves converge to ~1e-15
        assert np.abs(got).max() > 1e-3  # a real error, not a zero both agree on


# ----------------------------------------------------------------------------- cells


def test_cell_compensates_with_the_nominal_model(planar2, b2):
    """A heavier plant under the nominal G ends at the predicted error; the same plant with
    its own G (what a wrong G_c would give) ends at the set point."""
    task = _task(planar2, b2, ("mass_scale",), duration=20.0)
    cell = run_cell(task, (1.25,))
    assert not cell.diverged
    np.testing.assert_allclose(cell.final_error, cell.predicted_error, atol=1e-8)  # 20 s: transient < 1e-8 rad
    assert np.abs(cell.final_error).max() > 1e-3
    plant_model = perturbed_model(planar2.model, mass_scale=1.25)
    from dataclasses import replace

    plant = replace(planar2, model=plant_model, data=plant_model.createData())
    gains = tune(planar2, 4, bounds=b2)
    own = simulate(plant, gains, qd=QD2, duration=20.0)  # G_c = the plant's own: no static error
    assert np.abs(own.error()[-1]).max() < 1e-8
    nominal = simulate(plant, gains, qd=QD2, duration=20.0, gravity_model=planar2.model)
    np.testing.assert_array_equal(nominal.error()[-1], cell.final_error)


def test_a_diverging_cell_is_a_result(planar2, b2):
    task = _task(planar2, b2, ("kp_scale",))
    fine, blown = run_cell(task, (1.0,)), run_cell(task, (1e6,))  # dt sqrt(kp/M) >> 2 at 1e6
    assert not fine.diverged and math.isnan(fine.divergence_time)
    assert blown.diverged and 0 < blown.divergence_time <= SHORT
    assert np.all(np.isnan(blown.final_error)) and math.isnan(blown.overshoot)


def test_a_worker_with_another_urdf_refuses(planar2):
    with pytest.raises(ModelError, match="differs from the one the sweep started with"):
        nominal_robot("planar2", (), (), (), "0" * 64)


def _task(robot, bounds, parameters, *, duration=SHORT) -> Task:
    return Task(
        robot="planar2",
        urdf_sha256=urdf_digest(robot),
        lock=(),
        package_dirs=(),
        allow_mesh_dirs=(),
        rule=Method4(alpha=1.2),
        bounds=bounds,
        parameters=parameters,
        qd=QD2,
        q0=(0.0, 0.0),
        duration=duration,
        dt=1e-3,
        scheme="semi-implicit",
        payload_frame="link2",
    )


# ----------------------------------------------------------------------------- executors


@pytest.fixture(scope="module")
def one_worker(b2):
    return sweep("planar2", 4, params=SMALL_GRID, qd=QD2, duration=SHORT, bounds=b2, workers=1)


def _same(a: SweepResult, b: SweepResult) -> None:
    for name in ("values", "diverged", "final_error", "predicted_error", "l2_error", "overshoot", "peak_tau", "kp"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_one_and_two_workers_agree(one_worker, b2):
    counted = []
    two = sweep("planar2", 4, params=SMALL_GRID, qd=QD2, duration=SHORT, bounds=b2, workers=2, progress=counted.append)
    assert one_worker.size == 50 and sum(counted) == 50
    _same(one_worker, two)  # the same arithmetic in any process: bitwise equal
    assert one_worker.workers == "process pool, 1 worker" and two.workers == "process pool, 2 workers"


def test_a_cell_here_agrees_with_the_pool(one_worker, planar2, b2):
    here = run_cell(_task(planar2, b2, ("alpha", "mass_scale")), tuple(one_worker.values[17]))
    np.testing.assert_array_equal(here.final_error, one_worker.final_error[17])
    np.testing.assert_array_equal(here.peak_tau, one_worker.peak_tau[17])


class _ReversedExecutor(concurrent.futures.Executor):
    """Runs the calls in a thread once ``expected`` were submitted, last first: results
    that come back in cell order did not rely on the completion order."""

    def __init__(self, expected: int) -> None:
        self._expected, self._calls = expected, []

    def submit(self, fn, /, *args, **kwargs):
        future: concurrent.futures.Future = concurrent.futures.Future()
        self._calls.append((future, fn, args, kwargs))
        if len(self._calls) == self._expected:
            threading.Thread(target=self._run, daemon=True).start()
        return future

    def _run(self) -> None:
        for future, fn, args, kwargs in reversed(self._calls):
            future.set_result(fn(*args, **kwargs))


def test_any_executor_and_any_completion_order(one_worker, b2):
    reversed_run = sweep(
        "planar2", 4, params=SMALL_GRID, qd=QD2, duration=SHORT, bounds=b2, executor=_ReversedExecutor(50)
    )
    _same(one_worker, reversed_run)
    assert reversed_run.workers == "_ReversedExecutor"


def test_dask_local_cluster(one_worker, b2):
    distributed = pytest.importorskip("distributed", reason="the Dask path needs distributed (pdg_pin[dask])")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    with cluster, distributed.Client(cluster) as client:
        on_dask = sweep(
            "planar2", 4, params=SMALL_GRID, qd=QD2, duration=SHORT, bounds=b2, executor=client.get_executor()
        )  # Dask's default pure=True: cells still distinct
    _same(one_worker, on_dask)


def test_request_errors_before_any_cell(planar2, b2):
    with pytest.raises(InputError, match="alpha is Method 4's factor"):
        sweep("planar2", 3, params={"alpha": [1.0]}, qd=QD2, bounds=b2)
    with pytest.raises(InputError, match="alpha is Method 4's factor"):
        sweep("planar2", Method3(), params={"alpha": [1.0]}, qd=QD2, bounds=b2)
    with pytest.raises(InputError, match="options go into the rule object"):
        sweep("planar2", Method4(), params={"alpha": [1.5]}, qd=QD2, bounds=b2, tuning={"alpha": 2.0})
    with pytest.raises(InputError, match="not both"):
        sweep(
            "planar2",
            4,
            params={"alpha": [1.5]},
            qd=QD2,
            bounds=b2,
            workers=1,
            executor=concurrent.futures.ThreadPoolExecutor(1),
        )
    with pytest.raises(InputError, match="closed chain"):
        sweep("fourbar", 4, params={"mass_scale": [1.1]}, qd=(0.5,))
    with pytest.raises(InputError, match="must be a robot's name or URDF path"):
        sweep(planar2, 4, params={"alpha": [1.5]}, qd=QD2, bounds=b2)
    with pytest.raises(InputError, match="unknown option"):
        sweep("planar2", 4, params={"alpha": [1.5]}, qd=QD2, bounds=b2, tuning={"beta": 1})


def test_effort_excess_against_given_limits(b2):
    """effort_limit= replaces the URDF's limits (planar2's 1000 N m, never reached here)
    in effort_excess, 0 meaning none; the runs themselves do not change (nothing clamps)."""
    params = {"kp_scale": [1.0, 2.0]}
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        urdf = sweep("planar2", 4, params=params, qd=QD2, duration=SHORT, bounds=b2, executor=pool)
        limit = float(urdf.peak_tau[:, 0].min()) / 2  # below every cell's joint-1 peak
        given = sweep(
            "planar2", 4, params=params, qd=QD2, duration=SHORT, bounds=b2, executor=pool, effort_limit=[limit, 0.0]
        )
    assert urdf.effort_limit.tolist() == [1000.0, 1000.0] and urdf.summary()["effort_exceeded"] == 0
    np.testing.assert_array_equal(given.peak_tau, urdf.peak_tau)
    assert given.effort_limit[0] == limit and np.isinf(given.effort_limit[1])
    np.testing.assert_allclose(given.effort_excess, given.peak_tau[:, 0] / limit - 1, rtol=1e-15)
    assert given.summary()["effort_exceeded"] == 2
    assert given.to_dict()["effort_limit"] == [limit, math.inf]  # inf: null in sweep.json
    with pytest.raises(InputError, match="effort_limit has 1 value"):
        sweep("planar2", 4, params=params, qd=QD2, bounds=b2, effort_limit=[5.0])


# ----------------------------------------------------------------------------- results and files


def test_result_is_frozen_and_pickles(one_worker):
    with pytest.raises(ValueError):
        one_worker.final_error[0, 0] = 1.0
    copy = pickle.loads(pickle.dumps(one_worker))
    _same(one_worker, copy)
    assert not copy.final_error.flags.writeable
    assert one_worker.grid(one_worker.final_error_norm).shape == (10, 5)


def test_files(one_worker, tmp_path):
    files = write_sweep(one_worker, tmp_path)
    assert files == ["sweep.csv", "sweep.json", "sweep.png"]
    rows = (tmp_path / "sweep.csv").read_text().splitlines()
    assert len(rows) == 51 and rows[0].startswith("cell,alpha,mass_scale,diverged,")
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert data["shape"] == [10, 5] and len(data["cells"]) == 50
    assert data["cells"][7]["final_error"] == pytest.approx(float(one_worker.final_error_norm[7]))
    assert (tmp_path / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from matplotlib.figure import Figure

    assert isinstance(sweep_figure(one_worker), Figure)


def test_diverged_cells_in_the_files(planar2, b2, tmp_path):
    result = sweep("planar2", 4, params={"kp_scale": [1.0, 1e6]}, qd=QD2, duration=SHORT, bounds=b2, workers=1)
    assert result.diverged.tolist() == [False, True]
    assert result.summary()["diverged"] == 1
    write_sweep(result, tmp_path)
    data = json.loads((tmp_path / "sweep.json").read_text())  # strict JSON: null, never NaN
    assert data["cells"][1]["diverged"] is True and data["cells"][1]["final_error"] is None
    row = csv_text(result).splitlines()[2].split(",")
    assert row[2] == "1" and row[4] == ""  # diverged, final_error empty


def test_alpha_shrinks_the_static_error_as_one_over_alpha(b2):
    """The robustness claim on planar2: with a +-20 % mass error, the steady-state error is
    the static equilibrium's and halves when alpha doubles (e* = (s - 1) Kp^-1 G(q*), Kp = alpha k_gi;
    only the equilibrium's small shift with alpha breaks the exact 1/alpha)."""
    result = sweep(
        "planar2",
        4,
        params={"alpha": [1.5, 3.0], "mass_scale": [0.8, 1.2]},
        qd=QD2,
        duration=20.0,
        bounds=b2,
        workers=1,
    )
    np.testing.assert_allclose(result.final_error, result.predicted_error, atol=1e-8)  # settled after 20 s
    error = result.grid(result.final_error_norm)
    assert np.all(error > 1e-3)  # alpha does not remove the error
    np.testing.assert_allclose(error[1] / error[0], 0.5, rtol=0.05)  # measured 1-2 % off 0.5 on planar6
