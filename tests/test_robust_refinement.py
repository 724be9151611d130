"""Lemma 3's refinement: a certified stop, suprema that do not depend on the samples, and a value
that did not converge never reported as a supremum."""

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

from coop_pin.cli import main
from coop_pin.model.arm import Arm
from coop_pin.robust import nominal_estimate, sweep
from coop_pin.robust.model_errors import PAYLOAD_FREE, TERM_NAMES, VELOCITY_FREE
from coop_pin.robust.sweep import (
    GRADIENT_TOL,
    MAXITER,
    STEP,
    Extremes,
    UncertainSet,
    local_maxima,
    refine,
    refine_together,
    sobol_points,
)

SAMPLES = 1024          # per seed: the 4096-sample property of docs/lemma3.md at a quarter of the samples
STARTS, HOPS = 8, 1     # CI size (the default is 32 starts, hopping until 3 idle hops in a row)
AGREEMENT = 0.02        # refined suprema of different Sobol seeds agree within 2 %
NEIGHBOURHOOD = 1e-3    # half-width of the unit-cube box searched around a refined maximum
ABOVE_TOL = 1e-7        # relative: |gradient| <= GRADIENT_TOL times the box, plus round-off


@pytest.fixture(scope="module")
def setup():
    arm = Arm.from_robot("panda")      # links 10 % (one realization, seed 0), payload 0-3 kg unknown
    return UncertainSet(arm, (0.0, 3.0), (0.0, 0.0, 0.05), 0.1, seed=0), nominal_estimate(arm)


@pytest.fixture(scope="module")
def refined(setup):
    """alpha (3.75), Phi (3.76) and ||Lambda^-1|| refined from three Sobol seeds of the same set."""
    uset, est = setup
    out = {}
    for seed in (0, 1, 2):
        x = sobol_points(uset.dim, 0, SAMPLES, seed)
        ext = Extremes(STARTS)
        ext.update(uset.terms(est, x), x)
        for name in ("alpha", "phi", "inv_inertia_norm"):
            out[name, seed] = refine(uset, est, name, ext.points[name], float(ext.values[name][0]), HOPS)
    return out


def test_suprema_of_three_sobol_seeds_agree(refined):
    for name in ("alpha", "phi", "inv_inertia_norm"):
        values = [refined[name, seed].refined for seed in (0, 1, 2)]
        assert all(refined[name, seed].converged for seed in (0, 1, 2)), f"{name}: a seed did not converge"
        assert max(values) <= (1 + AGREEMENT) * min(values), f"{name}: seeds disagree, {values}"
        sampled = [refined[name, seed].sampled for seed in (0, 1, 2)]
        assert min(values) > max(sampled), f"{name}: refinement did not move beyond every seed's samples"


def test_refined_value_is_a_local_maximum(setup, refined):
    """No point of a small box around the refined state (cube coordinates, clipped to the cube) is
    higher, by the Python reference (not the kernel the refinement ran on)."""
    uset, est = setup
    rng = np.random.default_rng(7)
    for (name, seed), s in refined.items():
        if seed:
            continue
        n = uset.nominal.nv
        arm = uset.nominal
        centre = np.concatenate([(s.q - arm.lower) / (arm.upper - arm.lower),
                                 0.5 * (s.v / arm.velocity_limit + 1.0), [s.payload / 3.0]])
        pts = np.clip(centre + rng.uniform(-NEIGHBOURHOOD, NEIGHBOURHOOD, (256, 2 * n + 1)), 0.0, 1.0)
        near = getattr(uset.reference_terms(est, pts), name)
        assert s.gradient <= GRADIENT_TOL
        assert near.max() <= s.refined * (1 + ABOVE_TOL), f"{name}: a higher point next to the refined maximum"


def test_quantities_refined_together_reach_what_each_reaches_alone(setup, refined):
    """refine_together runs the local maximizations of several quantities in one lockstep (their
    rounds share kernel calls, those of the Gamma terms without the eigenvalue work): each supremum,
    its state, convergence, gradient, last step and start counts are, bit for bit, those of
    refine run alone on that quantity (the ``refined`` fixture, seed 0)."""
    uset, est = setup
    x = sobol_points(uset.dim, 0, SAMPLES, 0)
    ext = Extremes(STARTS)
    ext.update(uset.terms(est, x), x)
    names = ("alpha", "phi", "inv_inertia_norm")
    together = dict(refine_together(uset, est, {n: ext.points[n] for n in names},
                                    {n: float(ext.values[n][0]) for n in names}, HOPS))
    assert sorted(together) == sorted(names)
    for name in names:
        alone, both = refined[name, 0], together[name]
        for field in ("sampled", "refined", "moved", "payload", "converged", "gradient", "last_step", "starts",
                      "agreeing"):
            assert getattr(both, field) == getattr(alone, field), f"{name}.{field}"
        assert np.array_equal(both.q, alone.q) and np.array_equal(both.v, alone.v), name


def central_differences(y, x0, uset, est, name, scale):
    """``-name / scale`` at ``x0`` with its coordinates ``uset.coordinates(name)`` set to ``y``, and its
    central-difference gradient (one-sided on the cube's faces), written out coordinate by coordinate."""
    free = uset.coordinates(name)
    up, down = np.minimum(y + STEP, 1.0) - y, y - np.maximum(y - STEP, 0.0)
    pts = np.repeat(x0[None, :], 2 * len(y) + 1, axis=0)
    for i, j in enumerate(free):
        pts[:, j] = y[i]
        pts[1 + i, j] += up[i]
        pts[1 + len(y) + i, j] -= down[i]
    f = getattr(uset.terms(est, pts, name), name) / scale
    return -float(f[0]), -(f[1:len(y) + 1] - f[len(y) + 1:]) / (up + down)


def test_runs_in_lockstep_stop_where_scipy_minimize_stops_alone(setup):
    """local_maxima drives L-BFGS-B's core itself, three runs in lockstep on one kernel call a round:
    each run's maximum and point are, bit for bit, those of scipy.optimize.minimize (L-BFGS-B, the
    documented options) run alone on the same central differences (:func:`central_differences`)."""
    uset, est = setup
    starts = sobol_points(uset.dim, 0, 3, 5)
    for name in ("phi", "alpha"):                      # 15 and 8 free coordinates
        free, scale = uset.coordinates(name), 7.0
        for x0, run in zip(starts, local_maxima(uset, est, name, starts, scale)):
            alone = minimize(central_differences, x0[free], args=(x0, uset, est, name, scale), jac=True,
                             method="L-BFGS-B", bounds=[(0.0, 1.0)] * len(free),
                             options={"maxiter": MAXITER, "ftol": 0.0, "gtol": 0.1 * GRADIENT_TOL})
            assert run.value == -alone.fun * scale and np.array_equal(run.x[free], alone.x), name
            assert np.array_equal(np.delete(run.x, free), np.delete(x0, free)), name
            assert alone.success and run.converged, name


def test_runs_in_lockstep_stop_at_the_iteration_limit_where_minimize_stops(setup, monkeypatch):
    """At an iteration limit of 3 every run stops unconverged where scipy.optimize.minimize stops
    alone with maxiter 3 (its STOP 504), at the same point, and is not reported as converged."""
    from coop_pin.robust import sweep
    uset, est = setup
    monkeypatch.setattr(sweep, "MAXITER", 3)
    starts = sobol_points(uset.dim, 0, 2, 7)
    free, scale = uset.coordinates("phi"), 7.0
    for x0, run in zip(starts, local_maxima(uset, est, "phi", starts, scale)):
        alone = minimize(central_differences, x0[free], args=(x0, uset, est, "phi", scale), jac=True,
                         method="L-BFGS-B", bounds=[(0.0, 1.0)] * len(free),
                         options={"maxiter": 3, "ftol": 0.0, "gtol": 0.1 * GRADIENT_TOL})
        assert alone.nit == 3 and not alone.success and not run.converged
        assert run.value == -alone.fun * scale and np.array_equal(run.x[free], alone.x)


def test_the_private_l_bfgs_b_core_is_driven_only_where_its_signature_is_known(monkeypatch):
    """Outside the scipy versions of SCIPY_CORE the refinement refuses to run, naming the version found
    and those expected; the core's ERROR task (here: no coordinate to search) is raised, not taken
    for a stop."""
    import scipy

    from coop_pin.robust import sweep
    (low, high) = sweep.SCIPY_CORE                               # the pin that pyproject.toml installs
    pyproject = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert f'"scipy>={low[0]}.{low[1]},<{high[0]}.{high[1]}"' in pyproject
    sweep._lbfgsb_core.cache_clear()
    monkeypatch.setattr(scipy, "__version__", "1.18.0")
    with pytest.raises(ImportError, match=r"scipy 1\.18\.0: .* scipy >= 1\.15, < 1\.18"):
        sweep._Run(np.zeros(3), np.arange(3)).advance()
    monkeypatch.undo()
    sweep._lbfgsb_core.cache_clear()
    with pytest.raises(RuntimeError, match="refused the refinement's run on 0 coordinates"):
        sweep._Run(np.zeros(3), np.arange(0)).advance()


def test_a_quantity_is_searched_over_the_coordinates_it_depends_on(setup):
    """UncertainSet.coordinates: the terms of VELOCITY_FREE do not move with v, nor those of
    PAYLOAD_FREE with the payload, by the reference and by the terms the refinement runs on; the
    others do (so the coordinates a search leaves out are exactly those it has nothing to gain in)."""
    uset, est = setup
    n = uset.nominal.nv
    x = sobol_points(uset.dim, 0, 32, 3)
    other = x.copy()
    other[:, n:] = sobol_points(uset.dim, 32, 32, 3)[:, n:]       # other velocities and payloads
    payload_only = x.copy()
    payload_only[:, 2 * n:] = other[:, 2 * n:]
    for terms in (uset.reference_terms, uset.terms):
        at, moved, paid = terms(est, x), terms(est, other), terms(est, payload_only)
        for name in TERM_NAMES:
            free = uset.coordinates(name)
            assert np.array_equal(free[:n], np.arange(n)), name
            assert (n in free) == (name not in VELOCITY_FREE) and (2 * n in free) == (name not in PAYLOAD_FREE)
            with_v = getattr(moved, name) != getattr(paid, name)          # the two differ in v alone
            with_payload = getattr(paid, name) != getattr(at, name)       # in the payload alone
            assert (not with_v.any()) if name in VELOCITY_FREE else with_v.all(), f"{name} and v"
            assert (not with_payload.any()) if name in PAYLOAD_FREE else with_payload.all(), f"{name} and the payload"


def test_a_run_stopped_early_is_a_lower_bound_not_a_supremum(setup, tmp_path, capsys, monkeypatch):
    uset, est = setup
    monkeypatch.setattr(sweep, "MAXITER", 2)
    x = sobol_points(uset.dim, 0, 64, 0)
    ext = Extremes(1)
    ext.update(uset.terms(est, x), x)
    s = refine(uset, est, "alpha", ext.points["alpha"], float(ext.values["alpha"][0]), hops=0)
    assert not s.converged and s.gradient > GRADIENT_TOL and s.starts == 1
    rc = main(["bounds", "panda", "--samples", "64", "--starts", "1", "--hops", "0", "--out", str(tmp_path / "s")])
    out = capsys.readouterr().out
    assert rc == 0
    alpha = next(line for line in out.splitlines() if line.strip().startswith("alpha (3.75)")).split()
    assert alpha[3] == ">=" and "NO" in alpha, f"a non-converged alpha printed as a supremum: {alpha}"
    assert "rho (3.79) = Phi = >=" in out, "a gain from a non-converged Phi printed as a value"


def test_hops_go_on_while_the_maxima_they_leave_climb(monkeypatch):
    """The hop rule on a landscape of known maxima (each start its own local maximum, a fake
    local_maxima): of six maxima 10 > 9 > ... > 5, hopping from 9 climbs to 9.5 (below the best) and
    from 7 to 12. Hopping the 3 highest alone (the old default) ends at 10; the rule, three idle
    hops in a row, goes past 9's climb to 7's and reaches 12; hops=1 stops after the idle 10."""
    dim = 15
    starts = np.full((6, dim), 0.5)
    starts[np.arange(6), np.arange(6)] = 0.2                # start k: coordinate k at 0.2
    climbs = {1: 9.5, 3: 12.0}                              # start k mirrored in coordinate k (0.8)
    values = {tuple(s): 10.0 - k for k, s in enumerate(starts)}
    for k, v in climbs.items():
        values[tuple(np.where(np.arange(dim) == k, 0.8, starts[k]))] = v
    hopped = []

    def fake_local_maxima(uset, estimate, quantity, x0s, scale):
        hopped.extend(tuple(x0) for x0 in x0s)
        return [sweep.LocalMax(values.get(tuple(x0), 0.0), x0, 0.0, 0.0, True) for x0 in x0s]

    monkeypatch.setattr(sweep, "local_maxima", fake_local_maxima)
    cube = type("Cube", (), {"states": staticmethod(lambda x: (x[:, :7], x[:, 7:14], x[:, 14])),
                             "coordinates": staticmethod(lambda quantity: np.arange(dim))})()
    assert refine(cube, None, "inv_phi", starts, 10.0, hops=3).refined == 12.0
    assert refine(cube, None, "inv_phi", starts, 10.0, hops=1).refined == 10.0
    hopped.clear()
    assert refine(cube, None, "inv_phi", starts, 10.0, hops=0).refined == 10.0 and len(hopped) == 6
