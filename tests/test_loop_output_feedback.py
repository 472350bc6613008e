"""Output feedback in the closed loop (workbench.loop.output_feedback) against independent
truths."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2
from test_loop_observer import riccati_by_iteration  # tests/ is on sys.path under pytest

import workbench as wb
from workbench.loop.output_feedback import DisturbedModalPlant, innovations, spillover_study
from workbench.policy.switching import Study
from workbench.reference.mpc import batch_lq_gain
from workbench.scenario.toml import load_scenario

SENSORS = (0.2, 0.45, 0.8)


def _scenario(**kw):
    base = dict(sensors=SENSORS, measurement_noise=1e-3, n_modes=10, horizon=30)
    return dataclasses.replace(wb.paper_scenario(), **{**base, **kw})


def test_noise_free_from_the_exact_estimate_equals_full_state():
    """With the modal plant of the model's own n modes the model is exact, the readings are
    C x, and from x_hat(0|-1) = x(0) every innovation is zero: the same run as full state."""
    sc = _scenario(measurement_noise=0.0, initial_estimate="exact")
    full = dataclasses.replace(sc, sensors=())
    plant = wb.ModalPlant(sc.pde, dt=sc.dt, n_modes=sc.n_modes)
    a = wb.simulate(full, 60, plant=plant)
    b = wb.simulate(sc, 60, plant=plant)
    assert np.max(np.abs(a.u - b.u)) < 1e-9
    assert np.max(np.abs(a.modes - b.modes)) < 1e-9
    assert np.max(np.abs(b.estimate - b.modes)) < 1e-9
    assert abs(a.cost - b.cost) < 1e-9 * a.cost
    assert [d.choice for d in a.decisions] == [d.choice for d in b.decisions]
    # full state records its estimate as the true modal state, and no readings
    assert np.array_equal(a.estimate, a.modes) and a.measurements.shape == (0, 61)
    obs = Study(sc).observer
    assert np.max(np.abs(b.measurements - obs.C @ b.modes)) < 1e-12


def test_separation_of_the_unconstrained_linear_loop():
    """No bounds: the MPC is a linear law u = K x_hat. The closed loop of plant and filter,
    built from the workbench's own solve and update, has the eigenvalues of A + B K
    (the controller) together with those of (I - L C) A (the observer), where K comes from
    the batch least-squares reference and L from a plain Riccati iteration.

    The solves are the KKT-certified fast path's, exact to rounding: the readable
    default is exact only to Clarabel's tolerances (1e-8), which would blur the check."""
    model = wb.modal_model(wb.ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=6, dt=0.016)
    assert_separation(model, SENSORS, 0.1)


def test_innovations_pass_a_chi2_consistency_test():
    """A plant that meets the filter's assumptions (the model's n modes, disturbed by the
    assumed process noise) and noisy readings: the normalized innovation squared summed
    over the run is chi-square with m T degrees of freedom; two-sided test at 99 %."""
    sc = _scenario(measurement_noise=1e-2, process_noise=1e-2, noise_seed=7)
    plant = DisturbedModalPlant(sc.pde, sc.dt, sc.n_modes, std=sc.process_noise, seed=8)
    hist = wb.simulate(sc, 200, policy="fixed", plant=plant)
    obs = Study(sc).observer
    nu = innovations(obs, hist)[20:]  # after the filter forgot its prior (|eig| < 0.86)
    total = sum(obs.nis(v) for v in nu)
    dof = nu.size
    assert chi2.ppf(0.005, dof) < total < chi2.ppf(0.995, dof), (total, dof)
    # and the test has teeth: a filter that believes the readings ten times less noisy fails
    overconfident = wb.build_observer(obs.model, SENSORS, 1e-3, 1e-2)
    S = overconfident.innovation_covariance
    wrong = sum(float(v @ np.linalg.solve(S, v)) for v in nu)
    assert wrong > chi2.ppf(0.995, dof)


def test_the_same_seed_gives_a_bit_identical_run():
    sc = _scenario(noise_seed=3)
    a = wb.simulate(sc, 40, policy="fixed")
    b = wb.simulate(sc, 40, policy="fixed")
    for name in ("u", "modes", "estimate", "measurements", "constraint_value"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    c = wb.simulate(dataclasses.replace(sc, noise_seed=4), 40, policy="fixed")
    assert not np.array_equal(a.measurements, c.measurements)
    assert a.estimate.shape == a.modes.shape and a.measurements.shape == (3, 41)


def test_spillover_falls_with_the_number_of_model_modes():
    """Open loop on the FE plant, noise-free readings: the only error is what the truncated
    modes leave in the readings. It falls about tenfold from 5 to 15 and 15 to 40 modes."""
    pde = wb.ReactionDiffusion(kappa=0.15, eta=1.6631)
    res = spillover_study(pde, 0.016, SENSORS, mode_counts=(5, 15, 40), n_nodes=201)
    print("\nmodes, RMS error of the first 5 modal coordinates, RMS L2 error:")
    for row in zip(res["mode_counts"], res["rms_error"], res["l2_rms_error"], strict=True):
        print("  {:3d}  {:.3e}  {:.3e}".format(*row))
    e5, e15, e40 = res["rms_error"]
    assert e15 < 0.3 * e5 and e40 < 0.3 * e15
    l5, l15, l40 = res["l2_rms_error"]
    assert l5 > l15 > l40


def test_backoff_tightens_the_enforced_bounds():
    sc = _scenario(backoff=3.0)
    study = Study(sc)
    sigma = study.observer.point_std(sc.constraint_point)
    assert sigma > 0
    low, high = study.x_bounds
    assert np.isclose(low, sc.x_bounds[0] + 3 * sigma) and np.isclose(
        high, sc.x_bounds[1] - 3 * sigma
    )
    assert study.mpc.x_bounds == (low, high)
    assert Study(dataclasses.replace(sc, sensors=())).x_bounds == sc.x_bounds
    with pytest.raises(ValueError, match="backoff"):
        _ = Study(_scenario(backoff=1e6)).x_bounds


@pytest.mark.parametrize(
    "field, value",
    [
        ("sensors", (0.2, 0.2)),
        ("sensors", (1.5,)),
        ("measurement_noise", -1.0),
        ("process_noise", float("nan")),
        ("noise_seed", -1),
        ("initial_estimate", "oracle"),
        ("backoff", -1.0),
    ],
)
def test_scenario_refuses_bad_output_feedback_fields(field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(wb.paper_scenario(), **{field: value})


def test_scenario_fields_round_trip_through_toml_and_the_cli(tmp_path):
    from workbench.cli.parser import build_parser
    from workbench.cli.preflight import scenario_from_args

    sc = _scenario(noise_seed=5, backoff=2.0, initial_estimate="exact")
    assert load_scenario(sc.save(tmp_path / "of.toml")) == sc
    assert load_scenario(wb.paper_scenario().save(tmp_path / "fs.toml")).sensors == ()
    args = build_parser().parse_args(
        ["reproduce", "--sensors", "0.2,0.45,0.8", "--measurement-noise", "1e-3"]
    )
    got = scenario_from_args(args)
    assert got.sensors == SENSORS and got.measurement_noise == 1e-3
    with pytest.raises(ValueError, match="sensors"):
        _ = Study(dataclasses.replace(wb.paper_scenario(), sensors=(0.5,))).observer


def test_study_summary_compares_output_feedback_with_full_state():
    from workbench.report.results import comparison, run_study
    from workbench.report.summary_text import markdown as _markdown

    sc = _scenario(positions=(0.1, 0.5), backoff=3.0, horizon=50)
    result = run_study(sc, steps=30)
    summary = comparison(result)
    section = summary["output_feedback"]
    assert set(section["runs"]) == {
        "full state",
        "output feedback, no back-off",
        "output feedback, back-off k = 3",
    }
    full = section["runs"]["full state"]
    assert full["max_estimation_error"] == 0.0
    assert section["runs"]["output feedback, back-off k = 3"]["cost"] == result.switching.cost
    assert "Output feedback against full-state feedback" in _markdown(summary)
    # 0.5 is on the node of phi_1: from a noisy estimate (29f) fails there
    assert 0.5 in result.failed
    assert "output_feedback" not in comparison(run_study(dataclasses.replace(sc, sensors=()), 5))


def test_output_feedback_panel_reruns_and_refuses_a_blind_sensor_set():
    from workbench.panels.observer import output_feedback_panel

    panel = output_feedback_panel(_scenario(), steps=10)
    assert panel.error is None and len(panel.figures) == 2
    assert panel.numbers["max estimation error"] > panel.numbers["final estimation error"]
    assert panel.numbers["cost, full state"] > 0
    panel.set(sensor_1=0.5, sensor_2=0.5, sensor_3=0.5)
    panel.run()
    assert "sensors" in panel.error and "unstable mode" in panel.error
    panel.set(sensor_1=0.3, sensor_2=0.6, sensor_3=0.9, backoff=2.0, n_modes=8)
    panel.run()
    assert panel.error is None
    bundle = panel._repr_mimebundle_()
    data = bundle[0] if isinstance(bundle, tuple) else bundle  # (data, metadata) with alt text
    assert "image/png" in data


def assert_separation(model, sensors, q) -> np.ndarray:
    """The unconstrained loop of plant and filter at actuator position ``q``, built from the
    workbench's fast solve and observer update, has the eigenvalues of A + B K (K from the
    batch least-squares reference) and of (I - L C) A (L from a plain Riccati iteration),
    to 1e-10. Returns the expected eigenvalues."""
    N, Q, R = 20, 100.0, 0.01
    mpc = wb.build_mmpc(
        model, N, Q, R, u_bounds=None, x_bounds=None, constraint_point=None,
        formulation="condensed", solver="DAQP",
    )  # fmt: skip
    obs = wb.build_observer(model, sensors, 1e-3, 1e-2)
    n, A, B, C = model.n_modes, np.diag(model.A), model.B(q), obs.C

    def loop_step(z):  # z = (x(i), x_hat(i|i)) -> (x(i+1), x_hat(i+1|i+1))
        x, x_hat = z[:n], z[n:]
        u = mpc.solve(x_hat, q, fast=True).first_input
        x_next = A @ x + B * u
        return np.concatenate([x_next, obs.update(x_hat, u, C @ x_next, q)])

    M = np.column_stack([loop_step(e) for e in np.eye(2 * n)])
    K = batch_lq_gain(model.A, np.tile(B[:, None], (1, N)), Q, R, model.n_unstable)[0]
    W, V = 1e-4 * np.eye(n), 1e-6 * np.eye(C.shape[0])
    P = riccati_by_iteration(model.A, C, W, V)
    L = P @ C.T @ np.linalg.inv(C @ P @ C.T + V)
    expected = np.concatenate(
        [np.linalg.eigvals(A + np.outer(B, K)), np.linalg.eigvals((np.eye(n) - L @ C) @ A)]
    )
    got = np.linalg.eigvals(M)
    rows, cols = linear_sum_assignment(np.abs(got[:, None] - expected[None, :]))
    assert np.max(np.abs(got[rows] - expected[cols])) < 1e-10
    return expected
