"""The Lemma 3 sweep: suprema of the per-sample terms over an arm's state space and an
uncertainty set, eqs. (3.74)-(3.76).

The true robot is unknown within an :class:`UncertainSet`: one seeded realization of link
mass/inertia errors and any payload mass in ``payload_range`` (a sampled dimension). The
states ``(q, v, payload)`` fill the box joint limits x velocity limits x payload range with a
scrambled Sobol sequence; the sampled suprema (:class:`Extremes`, the top samples of every
term of :data:`~coop_pin.robust.model_errors.TERM_NAMES`) are then refined by local
maximization (:func:`refine`: L-BFGS-B on central differences, multi-start from the worst
samples and reflection hops across the velocity box's corners), since sampling underestimates a
supremum. Each refined value says how far it moved from the sampled one and whether its run
stopped at a certified local maximum (projected gradient below :data:`GRADIENT_TOL`); one that
did not is a lower bound of the supremum, not the supremum.

The payload enters the dynamics linearly (Lambda and Gamma are linear in the inertial
parameters), so the true model at payload ``m`` is interpolated exactly between the two
end-point models.

:func:`sweep_bounds` runs the sweep in memory. Over millions of states it runs as a campaign
(:mod:`coop_pin.experiments.campaigns`, job kind ``lemma3``): each job evaluates one chunk with
:func:`chunk_record` and stores the record in the campaign's Zarr store; at the end
:func:`merge_extremes` folds the records' top-k samples into one :class:`Extremes`, which
:func:`bounds_from_extremes` refines.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, field, fields

import numpy as np
import scipy
from scipy.stats import qmc

from coop_pin.model.arm import Arm
from coop_pin.model.errors import InputError
from coop_pin.model.progress import progress_bar
from coop_pin.model.robots import UNBOUNDED
from coop_pin.robust.compiled_terms import compiled_terms
from coop_pin.robust.model_errors import (
    GAMMA_TERMS,
    PAYLOAD_FREE,
    TERM_NAMES,
    VELOCITY_FREE,
    ModelErrorTerms,
    error_terms,
)
from coop_pin.robust.uncertain_models import (
    DiagonalEstimate,
    Estimate,
    as_estimate,
    batch_inertia,
    batch_nonlinear,
    nominal_estimate,
    perturbed,
)


@dataclass
class UncertainSet:
    """The set of "true" robots: ``nominal`` with seeded link errors and a payload in a range.

    Parameters
    ----------
    nominal : Arm
    payload_range : (float, float)
        Payload mass interval, kg, at ``payload_com`` (EE frame, m).
    link_error : float
        Relative link mass and inertia error ``s``: factors uniform in ``[1 - s, 1 + s]``,
        drawn once with ``seed`` (one realization, not sampled).
    velocity_fraction : float
        Velocities are sampled in ``+- velocity_fraction * velocity_limit``.

    Raises
    ------
    InputError
        ``name="payload_range"`` for a range that is not ``0 <= low <= high < inf``;
        ``name="velocity_limit"`` (``value``: the joints) when a joint's velocity limit is not
        finite (a URDF that gives none), which would make every supremum infinite.
    """

    nominal: Arm
    payload_range: tuple = (0.0, 0.0)
    payload_com: tuple = (0.0, 0.0, 0.0)
    link_error: float = 0.0
    seed: int = 0
    velocity_fraction: float = 1.0
    ends: tuple = field(init=False, repr=False)
    box: tuple = field(init=False, repr=False)

    def __post_init__(self):
        try:
            lo, hi = (float(x) for x in self.payload_range)
            ok = 0.0 <= lo <= hi < np.inf
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise InputError("payload_range", self.payload_range, "(low, high) with 0 <= low <= high < inf kg")
        self.payload_range = (lo, hi)
        _check_velocity_limits(self.nominal)
        s = self.link_error or None
        self.ends = tuple(perturbed(self.nominal, m, self.payload_com, s, s, seed=self.seed) for m in (lo, hi))
        arm = self.nominal    # the sampled box, read once (each Arm limit is a property call into Pinocchio)
        self.box = (arm.lower.copy(), arm.upper - arm.lower, arm.velocity_limit.copy())

    @property
    def dim(self) -> int:
        """Dimension of the sampled box: q, v, and the payload if its range is not a point."""
        return 2 * self.nominal.nv + (self.payload_range[1] > self.payload_range[0])

    def coordinates(self, quantity: str) -> np.ndarray:
        """Indices of the unit-cube coordinates that ``quantity`` (a name of
        :data:`~coop_pin.robust.model_errors.TERM_NAMES`) depends on: q always, v unless it is a
        term of Lambda and Lambda_hat alone (:data:`~.model_errors.VELOCITY_FREE`), the payload
        unless it is one of Lambda_hat alone (:data:`~.model_errors.PAYLOAD_FREE`) or its range is a point."""
        n = self.nominal.nv
        return np.concatenate([np.arange(n), [] if quantity in VELOCITY_FREE else np.arange(n, 2 * n),
                               [] if quantity in PAYLOAD_FREE else np.arange(2 * n, self.dim)]).astype(int)

    def states(self, x: np.ndarray):
        """Unit-cube points ``x`` (B, dim) -> ``q`` (B, n), ``v`` (B, n), payload mass (B,)."""
        (lower, span, vlim), n = self.box, len(self.box[0])
        q = np.multiply(x[:, :n], span)               # lower + x span, in place (a chunk's arrays are MB)
        q += lower
        v = np.multiply(x[:, n:2 * n], 2.0)           # (2 x - 1) velocity_fraction vlim
        v -= 1.0
        v *= self.velocity_fraction
        v *= vlim
        lo, hi = self.payload_range
        m = x[:, 2 * n] * (hi - lo) if self.dim > 2 * n else np.zeros(len(x))
        m += lo
        return q, v, m

    def payload_fraction(self, mass) -> np.ndarray | None:
        """``t = (mass - low) / (high - low)`` (B,) of payload ``mass`` (B,) kg; None for a point range."""
        lo, hi = self.payload_range
        return None if hi == lo else (mass - lo) / (hi - lo)

    def true_model(self, q, v, mass):
        """True Lambda (B, n, n) and Gamma (B, n) at payload ``mass`` (B,), exact interpolation."""
        t = self.payload_fraction(mass)
        L0, G0 = batch_inertia(self.ends[0], q), batch_nonlinear(self.ends[0], q, v)
        if t is None:
            return L0, G0
        L1, G1 = batch_inertia(self.ends[1], q), batch_nonlinear(self.ends[1], q, v)
        return L0 + t[:, None, None] * (L1 - L0), G0 + t[:, None] * (G1 - G0)

    def terms(self, estimate, x: np.ndarray, quantity: str | None = None) -> ModelErrorTerms:
        """Lemma 3's terms at unit-cube points ``x`` (B, dim): by the compiled kernel when it is
        built and knows the estimate (:mod:`.compiled_terms`), else by :meth:`reference_terms`.
        ``quantity``: the one term the caller reads (None: all); where it is one of
        :data:`~.model_errors.GAMMA_TERMS` the kernel leaves the others NaN (no eigenvalue work)."""
        q, v, m = self.states(x)
        est = as_estimate(estimate)
        t = self.payload_fraction(m)
        out = compiled_terms(self.ends[0], None if t is None else self.ends[1], t, est, q, v,
                             eigenvalues=quantity not in GAMMA_TERMS)
        return out if out is not None else self._reference(est, q, v, m)

    def reference_terms(self, estimate, x: np.ndarray) -> ModelErrorTerms:
        """:meth:`terms` by the Python reference (the compiled kernel's oracle): the models of
        :meth:`true_model` and the estimate, the terms of :func:`~.model_errors.error_terms`."""
        q, v, m = self.states(x)
        return self._reference(as_estimate(estimate), q, v, m)

    def _reference(self, est: Estimate, q, v, m) -> ModelErrorTerms:
        L, G = self.true_model(q, v, m)
        return error_terms(L, G, est.inertia(q), est.nonlinear(q, v))


def _check_velocity_limits(arm) -> None:
    """Refuse an arm with a joint whose velocity limit is not finite (a URDF that gives none): the
    sweep draws joint velocities within the limits, so its suprema would be infinite."""
    missing = [arm.model.names[int(j) + 1] for j in np.flatnonzero(~(arm.velocity_limit < UNBOUNDED))]
    if missing:
        example = f"{{ {missing[0]} = 2.0 }}"
        raise InputError("velocity_limit", missing, f"finite joint velocity limits (Lemma 3's sweep draws joint "
                         f"velocities within them) for every joint of arm {arm.name!r}: give each a <limit "
                         f"velocity=...> in the URDF, or in the scenario the arm's velocity_limits = {example} (rad/s)")


def sobol_points(dim: int, start: int, count: int, seed: int) -> np.ndarray:
    """Points ``start .. start+count-1`` of one scrambled Sobol sequence in [0, 1)^dim."""
    engine = qmc.Sobol(dim, scramble=True, seed=seed)
    if start:
        _skip(engine, start)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The balance properties of Sobol")
        return engine.random(count)


def _skip(engine: qmc.Sobol, n: int) -> None:
    """``engine.fast_forward(n)`` of a fresh engine in O(log n) steps instead of scipy's loop over the
    ``n`` points skipped (~17 ns a point of 15 dimensions: the 16 chunks of a 10^6-sample sweep skip
    7.9e6 points, 0.14 s; its skips grow with the square of the samples).

    The generator runs in Gray-code order (Antonov and Saleev, USSR Comput. Math. Math. Phys. 19,
    1979): ``m`` steps from the first point XOR into the (scrambled) shift the direction numbers of
    the bits of ``gray(m) = m ^ (m >> 1)``, and scipy's ``fast_forward`` of a fresh engine makes
    ``n - 1`` steps and counts ``n`` points generated; this sets that state (scipy's private
    ``_quasi``, from ``_shift`` and ``_sv``), or calls ``fast_forward`` where the engine has no such
    attributes (another scipy). tests/test_robust_sweep.py compares the points with ``fast_forward``'s.
    """
    if not all(hasattr(engine, name) for name in ("_quasi", "_shift", "_sv", "bits", "num_generated")):
        engine.fast_forward(n)
        return
    gray = (n - 1) ^ ((n - 1) >> 1)
    bits = [j for j in range(engine.bits) if gray >> j & 1]
    engine._quasi = engine._shift ^ np.bitwise_xor.reduce(engine._sv[:, bits], axis=1) if bits else engine._shift.copy()
    engine.num_generated = n


#: Refinement: central-difference step in the unit cube (the kernel's values carry ~1e-12 relative
#: round-off, so the gradient's noise is ~1e-7 of the value per unit of the cube)
STEP = 1e-5
#: Refinement's certified stop: the projected gradient of ``quantity / |sampled|`` on the cube
#: (first-order optimality of a maximum on a box) at most this, well above the noise of ``STEP``
GRADIENT_TOL = 1e-5
#: L-BFGS-B iterations per start (a converged start on the Panda takes 20-60)
MAXITER = 1000
#: Two local maxima within this relative tolerance are the same value
AGREE = 1e-6
#: Multi-start: the worst samples are tried in rounds of this many, doubled each round, while a
#: round still finds a higher maximum
FIRST_ROUND = 8
#: The worst samples kept per quantity, the refinement's starts
TOP_K = 32
#: Reflection hops (:func:`_hop`) leave the highest distinct local maxima in turn, and stop after
#: this many in a row whose hops climbed no higher than the maximum they left
HOPS = 3


@dataclass
class Supremum:
    """Sampled and locally refined supremum of one quantity.

    Attributes
    ----------
    sampled : float          max over the samples
    refined : float          highest local maximum reached (>= sampled), reported as the supremum
                             only where ``converged``; else a lower bound of it
    moved : float            relative increase ``refined / sampled - 1``
    q, v : ndarray (n,)      state of the refined maximum; ``payload`` its payload mass, kg
    converged : bool         the run that reached ``refined`` stopped at a certified local maximum:
                             projected gradient <= :data:`GRADIENT_TOL` within :data:`MAXITER` iterations
    gradient : float         that projected gradient, ``|d(quantity / |sampled|)/dx|_inf`` on the cube
    last_step : float        relative change of the value between that run's last two evaluations
    starts : int             local maximizations run (sample starts and reflection hops)
    agreeing : int           of them, those that reached ``refined`` within :data:`AGREE`
    """

    sampled: float
    refined: float
    moved: float
    q: np.ndarray
    v: np.ndarray
    payload: float
    converged: bool
    gradient: float
    last_step: float
    starts: int
    agreeing: int


@dataclass
class LocalMax:
    """One local maximization: the value reached at unit-cube point ``x`` and how it stopped."""

    value: float
    x: np.ndarray
    gradient: float
    last_step: float
    converged: bool


def local_max(uset: UncertainSet, estimate: Estimate, quantity: str, x0: np.ndarray, scale: float) -> LocalMax:
    """L-BFGS-B on ``-quantity / scale`` over the unit cube from ``x0`` (dim,), to its certified stop
    (:func:`local_maxima` of one start)."""
    return local_maxima(uset, estimate, quantity, x0[None, :], scale)[0]


def local_maxima(uset: UncertainSet, estimate: Estimate, quantity: str, starts: np.ndarray,
                 scale: float) -> list[LocalMax]:
    """:func:`local_max` from each of ``starts`` (m, dim), the m runs in lockstep (:class:`_Lockstep`):
    every round is one kernel call of the central-difference stencils of every run still going."""
    lockstep = _Lockstep(uset, estimate)
    lockstep.add(quantity, quantity, starts, scale)
    while not (done := lockstep.round()):
        pass
    return done[0][1]


@dataclass
class _Search:
    """The runs of one :meth:`_Lockstep.add`: L-BFGS-B on ``-quantity / scale`` from each start."""

    key: object
    quantity: str
    scale: float
    coordinates: tuple
    runs: list


class _Lockstep:
    """Local maximizations (:class:`_Run`) of one or more quantities advancing in lockstep.

    Each run is L-BFGS-B on ``-quantity / scale`` over the coordinates the quantity depends on
    (:meth:`UncertainSet.coordinates`; the others keep their start values, the quantity's gradient
    in them is zero). A :meth:`round` evaluates the central-difference stencils (:func:`_stencils`)
    of every run still going, of every search added, in one kernel call per kind of evaluation (with
    or without the kernel's eigenvalue work, :data:`~.model_errors.GAMMA_TERMS`). The kernel computes
    each point apart, so a run's values, and where it stops, are those it reaches alone; one call a
    round instead of one a run saves the kernel's fixed cost and the Python around it, and driving
    L-BFGS-B's core directly saves ``scipy.optimize.minimize``'s own ~0.1 ms an evaluation.
    """

    def __init__(self, uset: UncertainSet, estimate: Estimate):
        self.uset, self.estimate, self.searches = uset, estimate, []

    def add(self, key, quantity: str, starts: np.ndarray, scale: float) -> None:
        """Start the runs of ``quantity / scale`` from ``starts`` (m, dim), known as ``key`` in :meth:`round`."""
        free = self.uset.coordinates(quantity)
        runs = [_Run(x0, free) for x0 in starts]
        for run in runs:
            run.going = run.advance()
        self.searches.append(_Search(key, quantity, scale, tuple(free), runs))

    def round(self) -> list:
        """Evaluate every run still going once; returns ``(key, [LocalMax of each start])`` of the
        searches whose runs have all stopped now (they leave the lockstep)."""
        going = [(s, r) for s in self.searches for r in s.runs if r.going]
        for eigenvalues in (True, False):
            group = [(s, r) for s, r in going if (s.quantity not in GAMMA_TERMS) == eigenvalues]
            if group:
                self._evaluate(group)
        done = [s for s in self.searches if not any(r.going for r in s.runs)]
        self.searches = [s for s in self.searches if any(r.going for r in s.runs)]
        return [(s.key, [r.result(s.scale) for r in s.runs]) for s in done]

    def _evaluate(self, group: list) -> None:
        """One kernel call of the stencils of the runs of ``group`` ((search, run) pairs of one kind
        of evaluation), runs of the same coordinates stacked together; answer each run and advance it
        to its next request."""
        blocks = {}
        for s, r in group:
            blocks.setdefault(s.coordinates, []).append((s, r))
        stencils = [_stencils(np.array([r.x0 for _, r in b]), b[0][1].free, np.array([r.y for _, r in b]))
                    for b in blocks.values()]
        pts = np.concatenate([p.reshape(-1, p.shape[-1]) for p, _ in stencils])
        terms = self.uset.terms(self.estimate, pts, group[0][0].quantity)
        at = 0
        for block, (p, widths) in zip(blocks.values(), stencils):
            f = _objective(terms, [s for s, _ in block], at, p.shape[1])
            at += p.shape[0] * p.shape[1]
            d = widths.shape[1]
            grads = (f[:, 1:d + 1] - f[:, d + 1:]) / widths
            for (_, run), value, grad in zip(block, f[:, 0].tolist(), grads):
                run.answer(value, grad)
                run.going = run.advance()


def _objective(terms: ModelErrorTerms, searches: list, at: int, width: int) -> np.ndarray:
    """``quantity / scale`` of each run's search (``searches``, one a run) at the run's ``width``
    stencil points, rows ``at ..`` of ``terms``: shape (runs, width)."""
    names = sorted({s.quantity for s in searches})
    runs = len(searches)
    table = [getattr(terms, name)[at:at + runs * width].reshape(runs, width) for name in names]
    f = table[0] if len(names) == 1 else np.stack(table)[[names.index(s.quantity) for s in searches], np.arange(runs)]
    return f / np.array([s.scale for s in searches])[:, None]


def _stencils(x: np.ndarray, free: np.ndarray, y: np.ndarray):
    """The ``2 d + 1`` unit-cube points of a central-difference gradient at each of ``x`` (R, dim)
    with its ``d`` coordinates ``free`` set to ``y`` (R, d), shape (R, 2 d + 1, dim): ``y``, then
    each coordinate :data:`STEP` up, then each down (one-sided on the cube's faces); and the
    differences' widths (R, d)."""
    up, down = np.minimum(y + STEP, 1.0) - y, y - np.maximum(y - STEP, 0.0)
    d, steps = y.shape[1], np.arange(1, y.shape[1] + 1)
    pts = np.repeat(x[:, None, :], 2 * d + 1, axis=1)
    pts[:, :, free] = y[:, None, :]
    pts[:, steps, free] += up
    pts[:, steps + d, free] -= down
    return pts, up + down


class _Run:
    """One L-BFGS-B run on [0, 1]^d from ``x0[free]``, driven through scipy's reverse-communication
    core (``scipy.optimize._lbfgsb.setulb``, scipy >= 1.15) as ``scipy.optimize.minimize`` drives it
    (method ``L-BFGS-B``, its default memory 10 and line search of 20 steps; ``ftol`` 0, ``gtol``
    ``0.1 * GRADIENT_TOL``, ``maxiter`` :data:`MAXITER`; no evaluation twice at one point), but
    with the evaluation outside: :meth:`advance` runs the core until it asks for the objective
    at ``y``, which :meth:`answer` gives."""

    MEMORY, LINE_SEARCH, MAXFUN = 10, 20, 15000      # minimize's maxcor, maxls, maxfun

    def __init__(self, x0: np.ndarray, free: np.ndarray):
        d, m = len(free), self.MEMORY
        self.x0, self.free, self.y = x0, free, x0[free].astype(float)
        self.f, self.g = 0.0, np.zeros(d)
        bounds = (np.zeros(d), np.ones(d), np.full(d, 2, np.int32))     # 2: bounded on both sides
        work = (np.zeros(2 * m * d + 5 * d + 11 * m * m + 8 * m), np.zeros(3 * d, np.int32))
        self.task, line_task = np.zeros(2, np.int32), np.zeros(2, np.int32)
        saved = (np.zeros(4, np.int32), np.zeros(44, np.int32), np.zeros(29))
        # the core's arguments before and after f (a float, passed by value): arrays it reads or updates in place
        self.before_f = (self.MEMORY, self.y, *bounds)
        self.after_f = (self.g, 0.0, 0.1 * GRADIENT_TOL, *work, self.task, *saved, self.LINE_SEARCH, line_task)
        self.iterations, self.trace, self.evaluated, self.going = 0, [], None, False
        self.core = _lbfgsb_core()

    def advance(self) -> bool:
        """Run the core to its next request: True when it asks for the objective at ``y`` (a point
        not yet evaluated), False once it has stopped. Raises RuntimeError where the core refuses
        the problem (its ERROR task)."""
        while True:
            self.core.setulb(*self.before_f, self.f, *self.after_f)
            task = self.task.item(0)
            if task == 3:                          # FG: f and g at y
                if self.y.tolist() != self.evaluated:     # lists of floats: compared by value, as ==
                    return True
            elif task == 1:                        # a new iteration
                self.iterations += 1
                if self.iterations >= MAXITER:
                    self.task[:] = 5, 504          # STOP: the iteration limit
                elif len(self.trace) > self.MAXFUN:
                    self.task[:] = 5, 502          # STOP: the evaluation limit
            elif task == 7:                        # ERROR: the core refused the problem
                raise RuntimeError(f"L-BFGS-B refused the refinement's run on {len(self.y)} coordinates: "
                                   f"task {self.task[1]} (scipy.optimize._lbfgsb_py.task_messages)")
            else:
                return False

    def answer(self, value: float, grad: np.ndarray) -> None:
        """``quantity / scale`` at ``y`` and its gradient (d,): the objective is their negative."""
        self.f = -value
        np.negative(grad, out=self.g)
        self.evaluated = self.y.tolist()
        self.trace.append(value)

    def result(self, scale: float) -> LocalMax:
        """The maximum reached, ``quantity = -f scale``, at the full unit-cube point, and how it stopped."""
        grad = _projected_gradient(self.y, self.g)
        last = abs(self.trace[-1] - self.trace[-2]) / max(abs(self.trace[-1]), 1e-300) if len(self.trace) > 1 else 0.0
        x = self.x0.copy()
        x[self.free] = self.y
        return LocalMax(-self.f * scale, x, grad, last, grad <= GRADIENT_TOL and self.iterations < MAXITER)


#: The scipy versions whose private L-BFGS-B core (``scipy.optimize._lbfgsb.setulb``) :class:`_Run`
#: calls with the signature it knows: from 1.15 (the C port, ``ln_task``), tested up to 1.17
SCIPY_CORE = ((1, 15), (1, 18))


@functools.cache
def _lbfgsb_core():
    """scipy's L-BFGS-B core module, after checking scipy's version is within :data:`SCIPY_CORE`.

    Raises
    ------
    ImportError
        Another scipy (e.g. one installed beside coop_pin without its pins): naming the version found
        and the versions expected.
    """
    found = tuple(int(p) for p in scipy.__version__.split(".")[:2])
    (low, high) = SCIPY_CORE
    if not low <= found < high:
        raise ImportError(f"scipy {scipy.__version__}: the Lemma 3 refinement drives scipy's private L-BFGS-B core, "
                          f"whose signature it knows for scipy >= {low[0]}.{low[1]}, < {high[0]}.{high[1]} "
                          f"(pip install 'scipy>={low[0]}.{low[1]},<{high[0]}.{high[1]}')")
    from scipy.optimize import _lbfgsb
    return _lbfgsb


def _projected_gradient(x, g) -> float:
    """``|P(g)|_inf`` for minimization on [0, 1]^dim: a component pointing out of the cube at a
    face (nothing to gain inside) counts zero."""
    g = np.where(((x <= 0.0) & (g > 0.0)) | ((x >= 1.0) & (g < 0.0)), 0.0, g)
    return float(np.max(np.abs(g)))


def refine(uset: UncertainSet, estimate: Estimate, quantity: str, starts: np.ndarray, sampled: float,
           hops: int = HOPS) -> Supremum:
    """Multi-start local maximization of ``quantity`` over the unit cube.

    ``starts`` (k, dim) are the worst samples, worst first (``starts[0]`` has the value
    ``sampled``). They are tried in rounds (:data:`FIRST_ROUND`, then twice as many, ...) while a
    round finds a higher maximum; then :func:`_hop` leaves the distinct local maxima by
    reflections, highest first, until ``hops`` in a row have climbed no higher than the maximum
    they left (so a landscape whose maxima lead by hops to higher ones is hopped further; 0: no
    hops). The supremum is the highest maximum reached. (:func:`_refinement` is the rule, run here
    on :func:`local_maxima`; :func:`refine_together` runs it for several quantities at once.)
    """
    search, answers = _refinement(uset, quantity, starts, sampled, hops), None
    while True:
        done, requests = _step(search, answers)
        if done:
            return requests
        answers = [local_maxima(uset, estimate, quantity, x0s, _scale(sampled)) for x0s in requests]


def refine_together(uset: UncertainSet, estimate: Estimate, starts: dict, sampled: dict, hops: int = HOPS):
    """:func:`refine` of every quantity of ``starts`` (name -> (k, dim)) from its ``sampled`` value
    (name -> float), the local maximizations of all of them in one :class:`_Lockstep` (a quantity's
    next ones join it as soon as its last ones stopped): each Supremum is the one :func:`refine`
    gives alone, in fewer kernel calls. Yields ``(name, Supremum)`` as each quantity finishes."""
    searches = {name: _refinement(uset, name, starts[name], sampled[name], hops) for name in starts}
    lockstep, answers, finished = _Lockstep(uset, estimate), {}, []

    def advance(name):
        done, requests = _step(searches[name], answers.pop(name, None))
        if done:
            finished.append((name, requests))
            return
        answers[name] = [None] * len(requests)
        for i, x0s in enumerate(requests):
            lockstep.add((name, i), name, x0s, _scale(sampled[name]))

    for name in searches:
        advance(name)
    while finished or lockstep.searches:
        yield from finished
        finished.clear()
        for (name, i), maxima in lockstep.round():
            answers[name][i] = maxima
            if all(a is not None for a in answers[name]):
                advance(name)


def _step(generator, answer):
    """Send ``answer`` to a generator of the refinement: ``(False, its next requests)``, or
    ``(True, its return value)`` once it has stopped."""
    try:
        return False, generator.send(answer)
    except StopIteration as stop:
        return True, stop.value


def _scale(sampled: float) -> float:
    """The refinement's objective is ``quantity / scale``, scale ``|sampled|`` (1 where it is 0)."""
    return abs(sampled) if sampled != 0.0 else 1.0


def _refinement(uset: UncertainSet, quantity: str, starts: np.ndarray, sampled: float, hops: int):
    """The rule of :func:`refine` as a generator: it yields lists of independent local maximizations,
    each the starts (m, dim) of one, is sent their lists of :class:`LocalMax` (in the same order),
    and returns the Supremum.

    The hops from the next ``hops - idle`` maxima (``idle``: the idle hops in a row so far) are
    certain to be made whatever they reach, since each adds at most one idle hop: they are asked
    for together, and their runs are taken in the order of the maxima, as one after the other.
    """
    found = []
    for end in _rounds(len(starts)):
        before = max((r.value for r in found), default=-np.inf)
        [maxima] = yield [starts[len(found):end]]
        found += maxima
        if max(r.value for r in found) <= before + AGREE * abs(before):
            break
    peaks, idle = _distinct(found) if hops > 0 else [], 0
    while peaks and idle < hops:
        batch, peaks = peaks[:hops - idle], peaks[hops - idle:]
        chains = yield from _side_by_side([_hop(uset, quantity, peak) for peak in batch])
        for peak, runs in zip(batch, chains):
            found += runs
            idle = idle + 1 if max(r.value for r in runs) <= peak.value + AGREE * abs(peak.value) else 0
    best = max(found, key=lambda r: r.value)
    agreeing = sum(r.value >= best.value - AGREE * abs(best.value) for r in found)
    q, v, m = uset.states(best.x[None, :])
    return Supremum(sampled, best.value, best.value / sampled - 1.0 if sampled > 0 else 0.0, q[0], v[0], float(m[0]),
                    best.converged, best.gradient, best.last_step, len(found), agreeing)


def _side_by_side(chains: list):
    """Run the generators ``chains`` (each as :func:`_hop`) side by side: each yield asks for the
    requests of every chain still going, together; returns the chains' results, in their order."""
    results, asked = [None] * len(chains), {}

    def advance(i, answer):
        done, out = _step(chains[i], answer)
        if done:
            results[i] = out
            asked.pop(i, None)
        else:
            asked[i] = out

    for i in range(len(chains)):
        advance(i, None)
    while asked:
        going = [(i, len(asked[i])) for i in asked]
        answers, at = (yield [x0s for i, _ in going for x0s in asked[i]]), 0
        for i, n in going:
            advance(i, answers[at:at + n])
            at += n
    return results


def _rounds(k: int):
    """Cumulative start counts of the rounds: FIRST_ROUND, 2 FIRST_ROUND, 4 FIRST_ROUND, ... then ``k``."""
    end = FIRST_ROUND
    while end < k:
        yield end
        end *= 2
    yield k


def _distinct(found: list) -> list:
    """The local maxima of ``found`` with distinct values (within :data:`AGREE`), highest first."""
    out = []
    for r in sorted(found, key=lambda r: -r.value):
        if all(abs(r.value - o.value) > AGREE * abs(o.value) for o in out):
            out.append(r)
    return out


def _hop(uset, quantity, peak: LocalMax):
    """Reflection hops from a local maximum: restart from the points that mirror one coordinate
    the quantity depends on (:meth:`UncertainSet.coordinates`), ``x_i -> 1 - x_i`` (a coordinate at
    a joint or velocity limit goes to the opposite one), move to the best maximum reached while it
    is higher, and return every run made (a generator, as :func:`_refinement`: it yields the starts
    of each local maximization and is sent their results).

    The terms of Lemma 3 peak at corners of the velocity box (Gamma is quadratic in v), so two
    local maxima often differ in the sign of a velocity, which no local search crosses.
    """
    runs, free = [], uset.coordinates(quantity)
    while True:
        mirrored = np.repeat(peak.x[None, :], len(free), axis=0)
        mirrored[np.arange(len(free)), free] = 1.0 - peak.x[free]
        [step] = yield [mirrored]
        runs += step
        top = max(step, key=lambda r: r.value)
        if top.value <= peak.value + AGREE * abs(peak.value):
            return runs
        peak = top


def _largest(values: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` largest of ``values`` (m,), largest first: a partition, then a sort of those
    ``k`` alone (a chunk's full sort cost as much as the rest of its record)."""
    top = np.argpartition(values, len(values) - k)[len(values) - k:] if len(values) > k else np.arange(len(values))
    return top[np.argsort(values[top])[::-1]]


@dataclass
class Extremes:
    """Running top-``k`` samples of every quantity in :data:`TERM_NAMES`, merged chunk by chunk.

    Attributes
    ----------
    values : dict of ndarray (<= k,)      largest values seen, descending
    points : dict of ndarray (<= k, dim)  their unit-cube points
    n : int                               samples seen
    n_fail : int                          samples with alpha >= 1, where (3.75) fails
    n_sym_fail : int                      samples where sym(Lambda^-1 Lambda_hat) is not
                                          positive definite (``sym_deficit >= 0``)
    """

    k: int = TOP_K
    values: dict = field(default_factory=dict)
    points: dict = field(default_factory=dict)
    n: int = 0
    n_fail: int = 0
    n_sym_fail: int = 0

    def update(self, terms: ModelErrorTerms, x: np.ndarray) -> None:
        """Merge one chunk's terms at its points ``x`` (B, dim)."""
        self._count(terms.alpha, terms.sym_deficit)
        for name in TERM_NAMES:
            self._keep_top(name, getattr(terms, name), x)

    def update_from_record(self, record: dict) -> None:
        """Merge one :func:`chunk_record`; its NaN values (padding of a short last chunk in a
        store) are not samples and are dropped."""
        valid = ~np.isnan(record["alpha"])
        valid = slice(None) if valid.all() else valid        # a full chunk: views, not copies
        self._count(record["alpha"][valid], record["sym_deficit"][valid])
        for name in TERM_NAMES:
            vals = record[name][valid]
            vals = vals[_largest(vals, self.k)]
            self._keep_top(name, vals, record[f"top_{name}_x"][: len(vals)])

    def _count(self, alpha: np.ndarray, sym_deficit: np.ndarray) -> None:
        """Count the samples, and those where (3.75) or the Euclidean relaxation fails."""
        self.n += len(alpha)
        self.n_fail += int(np.count_nonzero(alpha >= 1.0))
        self.n_sym_fail += int(np.count_nonzero(sym_deficit >= 0.0))

    def _keep_top(self, name: str, vals: np.ndarray, pts: np.ndarray) -> None:
        """Keep the ``k`` largest of the values seen and ``vals`` (m,) at ``pts`` (m, dim)."""
        vals = np.concatenate([self.values.get(name, []), vals])
        pts = np.concatenate([self.points.get(name, np.empty((0, pts.shape[1]))), pts])
        top = _largest(vals, self.k)
        self.values[name], self.points[name] = vals[top], pts[top]


@dataclass
class Failures:
    """Where (3.75) fails (alpha >= 1): count, fraction and the worst configurations."""

    count: int
    fraction: float
    alpha: np.ndarray    # (<= k,)
    q: np.ndarray        # (<= k, n), rad
    payload: np.ndarray  # (<= k,), kg


#: the :class:`LemmaBounds` fields of the terms whose supremum has a name of its own in the proof;
#: every other term's supremum is the field of the term's name
SUPREMUM_NAMES = {"inv_inertia_norm": "B_M", "inertia_norm": "inertia_max"}


@dataclass
class LemmaBounds:
    """Suprema of Lemma 3's terms over an uncertainty set (refined from ``n_samples`` samples).

    ``alpha`` (3.75), ``phi`` = Phi (3.76), ``B_M`` = sup ||Lambda^-1||, ``inertia_max`` =
    sup ||Lambda|| (so ``B_m = 1 / inertia_max.refined`` bounds eig(Lambda^-1) from below),
    ``inv_phi`` = sup ||Lambda^-1 (Gamma_hat - Gamma)||, ``alpha_radius`` = sup of the
    spectral radius of I - Lambda^-1 Lambda_hat (alpha in the Lambda- or Lambda_hat-weighted
    norm); ``cond``, ``inertia_error``, ``sym_deficit``, ``estimate_norm``, ``inv_phi_weighted``
    are the suprema of the :class:`~coop_pin.robust.model_errors.ModelErrorTerms` fields of the same
    names, and ``sym_fail_fraction`` the fraction of samples where sym(Lambda^-1 Lambda_hat)
    is not positive definite.
    """

    n_samples: int
    alpha: Supremum
    phi: Supremum
    B_M: Supremum
    inertia_max: Supremum
    inv_phi: Supremum
    alpha_radius: Supremum
    failures: Failures
    cond: Supremum
    inertia_error: Supremum
    sym_deficit: Supremum
    estimate_norm: Supremum
    inv_phi_weighted: Supremum
    sym_fail_fraction: float

    @property
    def B_m(self) -> float:
        """Lower bound of the eigenvalues of Lambda^-1, 1/(kg m^2)."""
        return 1.0 / self.inertia_max.refined

    def not_converged(self) -> tuple[str, ...]:
        """The fields whose refinement did not stop at a certified local maximum (lower bounds only)."""
        return tuple(f.name for f in fields(self) if isinstance(getattr(self, f.name), Supremum)
                     and not getattr(self, f.name).converged)

    @property
    def assumption_375_holds(self) -> bool:
        """(3.75) as the proof needs it: sup alpha < 1 strictly (the gain divides by 1 - alpha)."""
        return self.alpha.refined < 1.0


def bounds_from_extremes(uset: UncertainSet, estimate, ext: Extremes, n_starts: int | None = None,
                         hops: int = HOPS, progress: bool | None = None) -> LemmaBounds:
    """Refine every sampled supremum in ``ext`` by :func:`refine` from its ``n_starts`` worst
    samples (None: all ``ext.k``) and ``hops`` reflection hops, all quantities together
    (:func:`refine_together`).

    ``progress``: a bar over the quantities (None: on a terminal only).
    """
    est, sup = as_estimate(estimate), {}
    starts = {name: ext.points[name][:n_starts] for name in TERM_NAMES}
    sampled = {name: float(ext.values[name][0]) for name in TERM_NAMES}
    with progress_bar(len(TERM_NAMES), "refine", "sup", progress) as bar:
        for name, supremum in refine_together(uset, est, starts, sampled, hops):
            sup[name] = supremum
            bar.update()
    fail = ext.values["alpha"] >= 1.0
    q, _, m = uset.states(ext.points["alpha"][fail])
    failures = Failures(ext.n_fail, ext.n_fail / ext.n, ext.values["alpha"][fail], q, m)
    suprema = {SUPREMUM_NAMES.get(name, name): s for name, s in sup.items()}
    return LemmaBounds(n_samples=ext.n, failures=failures, sym_fail_fraction=ext.n_sym_fail / ext.n, **suprema)


def sweep_bounds(uset: UncertainSet, estimate, n_samples: int, seed: int = 0, chunk: int = 2**15,
                 k: int = TOP_K, n_starts: int | None = None, hops: int = HOPS) -> LemmaBounds:
    """Sobol sweep of ``n_samples`` states in memory, then local refinement; :func:`chunk_record`
    and :func:`merge_extremes` are the chunked, resumable on-disk version of the same computation."""
    est, ext = as_estimate(estimate), Extremes(k)
    for start in range(0, n_samples, chunk):
        x = sobol_points(uset.dim, start, min(chunk, n_samples - start), seed)
        ext.update(uset.terms(est, x), x)
    return bounds_from_extremes(uset, est, ext, n_starts, hops)


#: Samples of the pilot sweep that sizes the diagonal design (:func:`diagonal_design`)
PILOT_SAMPLES = 4096


def diagonal_design(uset: UncertainSet, seed: int) -> tuple[DiagonalEstimate, LemmaBounds]:
    """The diagonal design ``Lambda_hat = 2/(B_M+B_m) I`` (:meth:`DiagonalEstimate.from_bounds`), its
    ``B_m``, ``B_M`` from a :data:`PILOT_SAMPLES`-sample sweep of the nominal model over ``uset``
    (Sobol scrambling ``seed``); returns the estimate and the pilot's bounds."""
    pilot = sweep_bounds(uset, nominal_estimate(uset.nominal), PILOT_SAMPLES, seed=seed)
    return DiagonalEstimate.from_bounds(pilot.B_m, pilot.B_M.refined, gamma_arm=uset.nominal), pilot


def chunk_record(uset: UncertainSet, estimate, start: int, count: int, seed: int, k: int = TOP_K) -> dict:
    """Lemma 3's terms at Sobol points ``start .. start+count-1`` (scrambling ``seed``).

    Returns
    -------
    dict of ndarray
        Per quantity of :data:`~coop_pin.robust.model_errors.TERM_NAMES`: its values, shape (count,),
        and ``top_<name>_x``, the unit-cube points of its ``k`` largest values, shape (<= k, dim),
        descending.
    """
    x = sobol_points(uset.dim, start, count, seed)
    terms = uset.terms(as_estimate(estimate), x)
    record = {name: getattr(terms, name) for name in TERM_NAMES}
    for name in TERM_NAMES:
        record[f"top_{name}_x"] = x[_largest(record[name], k)]
    return record


def merge_extremes(records, k: int = TOP_K) -> Extremes:
    """Top-``k`` samples and the failure counts (alpha >= 1, (3.75); ``sym_deficit >= 0``) over chunk records.

    ``records`` is an iterable of :func:`chunk_record` dicts; NaN values (padding of a short
    last chunk in a store) are not samples and are dropped.
    """
    ext = Extremes(k)
    for rec in records:
        ext.update_from_record(rec)
    return ext
