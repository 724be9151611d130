"""Writes notebooks/05_lemma3_bounds.ipynb (without outputs): python notebooks/make_05_lemma3_bounds.py"""

from pathlib import Path

import nbformat as nbf

md, code = nbf.v4.new_markdown_cell, nbf.v4.new_code_cell
cells = [
    md("""# 05 — Lemma 3 on real arms: how large are alpha, Phi, rho, and the task-space disturbance?

Lemma 3 (thesis section 3.5) assumes (3.74)-(3.76): `sup ||xi_dd^d|| <= Q_M`,
`||I - Lambda^-1 Lambda_hat|| <= alpha`, `||Gamma_hat - Gamma|| <= Phi`, and picks the sliding gain
rho of (3.72). Here these suprema are computed for the Panda, xArm7 and Baxter (left) models of
example-robot-data, for two uncertainty levels and three designs of `Lambda_hat`:

* **nominal**: the URDF model (true robot: seeded link mass/inertia errors and an unknown payload),
* **nominal+mid payload**: the URDF model plus the middle of the payload range,
* **diagonal**: `Lambda_hat = 2/(B_M + B_m) I` of the robust-control literature, with
  `B_m <= eig(Lambda^-1) <= B_M` from the same sweep (Gamma_hat from the nominal model).

Sample counts are small so that this notebook runs in CI; every number is printed with its
sample count, and the suprema are refined by local maximization from the worst samples (the
"moved" columns say by how much sampling underestimated them). `coop-pin bounds` runs the same
computation with 10^6 samples (see README)."""),
    code("""import os
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: threaded BLAS on 7x7 work is 10-30x slower on a loaded 2-core box
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from scipy.linalg import block_diag

from coop_pin.arm import Arm
from coop_pin.robust import DiagonalEstimate, nominal_estimate, payload_estimate
from coop_pin.robust.bounds import UncertainSet, sobol_points, sweep_bounds
from coop_pin.robust.gain import book_gain, eta_check, gain_norm, sliding_gains
from coop_pin.robust.controller import RobustTracker
from coop_pin.robust.tracking import SineTrajectory, simulate_tracking
from coop_pin.robust.taskspace import task_space_bound

N = 512          # Sobol samples per sweep (CI size)
COM = (0.0, 0.0, 0.05)   # payload COM in the EE frame, m
LEVELS = {"links 5%": ((0.0, 0.0), 0.05), "links 10% + payload 0-3 kg": ((0.0, 3.0), 0.10)}
ARMS = {name: Arm.from_robot(name) for name in ("panda", "xarm7", "baxter_left")}
KP, KD = 100.0 * np.eye(7), 20.0 * np.eye(7)
TRAJ = SineTrajectory(np.array([0.0, -0.3, 0.0, -2.0, 0.0, 2.0, 0.8]), np.full(7, 0.2), np.linspace(1.0, 2.0, 7))
Q_M, E_MAX = TRAJ.acceleration_bound, 0.1   # (3.74) bound of the test trajectory; ||e|| region for rho
print(f"Q_M = {Q_M:.3f} rad/s^2, ||K|| = {gain_norm(KP, KD):.1f}, e_max = {E_MAX}")"""),
    md("## Suprema per arm, uncertainty level and estimate design"),
    code("""rows, results = [], {}
for arm_name, arm in ARMS.items():
    for level, (payload, link) in LEVELS.items():
        uset = UncertainSet(arm, payload, COM, link_error=link, seed=0)
        nominal = sweep_bounds(uset, nominal_estimate(arm), N, n_starts=1)
        designs = {"nominal": (nominal_estimate(arm), nominal)}
        if payload[1] > payload[0]:
            est = payload_estimate(arm, payload, COM)
            designs["nominal+mid payload"] = (est, sweep_bounds(uset, est, N, n_starts=1))
        diag = DiagonalEstimate.from_bounds(nominal.B_m, nominal.B_M.refined, gamma_arm=arm)
        designs["diagonal"] = (diag, sweep_bounds(uset, diag, N, n_starts=1))
        for design, (est, b) in designs.items():
            g = sliding_gains(b, Q_M, KP, KD, E_MAX)
            results[arm_name, level, design] = (uset, est, b, g)
            rows.append((arm_name, level, design, b))
print(f"{N} Sobol samples each, refined from the worst sample; 'moved' = refined/sampled - 1; "
      "alpha_L = spectral radius of I - Lambda^-1 Lambda_hat (alpha in the Lambda-weighted norm)")
print(f"{'arm':12s} {'level':27s} {'design':20s} {'alpha':>8s} {'moved':>6s} {'Phi N m':>8s} {'moved':>6s} "
      f"{'B_M':>8s} {'B_m':>7s} {'fail%':>6s} {'rho book':>10s} {'rho(3.79)':>9s} {'alpha_L':>8s}")
for arm_name, level, design, b in rows:
    g = results[arm_name, level, design][3]
    print(f"{arm_name:12s} {level:27s} {design:20s} {b.alpha.refined:8.4f} {100*b.alpha.moved:5.1f}% "
          f"{b.phi.refined:8.2f} {100*b.phi.moved:5.1f}% {b.B_M.refined:8.1f} {b.B_m:7.4f} "
          f"{100*b.failures.fraction:6.1f} {g.book:10.4g} {g.thesis:9.3g} {b.alpha_radius.refined:8.4f}")"""),
    code("""# checks: the diagonal design always meets (3.75) as the theory says; the nominal design does not
for (arm_name, level, design), (uset, est, b, g) in results.items():
    assert b.alpha.refined >= b.alpha.sampled and b.phi.refined >= b.phi.sampled
    assert b.alpha_radius.sampled <= b.alpha.sampled * (1 + 1e-12)  # spectral radius <= norm
    if design == "diagonal":
        a_priori = (b.B_M.refined - b.B_m) / (b.B_M.refined + b.B_m)
        assert b.alpha.sampled < 1.0, (arm_name, level)
        print(f"{arm_name:12s} {level:27s} diagonal: sup alpha {b.alpha.refined:.5f}, a priori bound "
              f"(B_M - B_m)/(B_M + B_m) = {a_priori:.5f}, amplification 1/(1 - alpha) = {1/(1-b.alpha.refined):.0f}")
assert results["panda", "links 5%", "nominal"][2].assumption_375_holds
assert not results["panda", "links 10% + payload 0-3 kg", "nominal"][2].assumption_375_holds"""),
    md("""**Reading.** With 5% link errors and no payload, the nominal model satisfies (3.75) (alpha < 1) but
the book gain rho is hundreds of rad/s^2, driven by `B_M Phi`: the distal joints' inertia is tiny
(`||Lambda^-1||` is in the hundreds to thousands, 1/(kg m^2); these URDFs carry no rotor
inertia), so a torque error of a few N m becomes a large acceleration error. A payload that the
model ignores breaks (3.75) outright (alpha >> 1 at most samples): an unmodelled 3 kg at the
flange is larger than the wrist's own inertia. Adding the mid-range payload to the model makes
alpha *worse*: over-estimating a small inertia is unbounded in `|1 - lambda_hat/lambda|`, while
under-estimating it is capped at 1. The diagonal design always gives alpha < 1, but alpha is so
close to 1 that `1/(1 - alpha)` amplifies rho by 10^2-10^4.

**The Euclidean norm of (3.75) is most of the problem.** `alpha_L`, the spectral radius of
`I - Lambda^-1 Lambda_hat` (its norm in the Lambda-weighted norm `||Lambda^(1/2) x||`), is
about the relative inertia error (0.04 for 5% link errors) and stays below 1 for an
unmodelled payload with the nominal model, while the Euclidean alpha is 0.4-0.6 and 6-13.
Whether Lemma 3's proof can be carried out in a configuration-dependent weighted norm is not
shown here; the numbers only say that the Euclidean (3.75) is a poor measure of model quality
for arms whose inertia matrix is this badly conditioned."""),
    md("## Where (3.75) fails"),
    code("""uset, est, b, g = results["panda", "links 10% + payload 0-3 kg", "nominal"]
print(f"panda, links 10% + payload 0-3 kg, nominal: alpha >= 1 at {b.failures.count} of {N} samples "
      f"({100*b.failures.fraction:.1f}%); worst sampled configurations:")
for a, q, m in zip(b.failures.alpha, b.failures.q, b.failures.payload):
    print(f"  alpha {a:6.3f}  payload {m:4.2f} kg  q = {np.round(q, 2)}")
print(f"refined sup alpha {b.alpha.refined:.3f} at payload {b.alpha.payload:.2f} kg, q = {np.round(b.alpha.q, 2)}")

fig, axes = plt.subplots(1, 3, figsize=(13, 3))
for ax, arm_name in zip(axes, ARMS):
    for level in LEVELS:
        uset, est, b, g = results[arm_name, level, "nominal"]
        alpha = uset.terms(est, sobol_points(uset.dim, 0, N, 0)).alpha
        ax.hist(alpha, bins=40, alpha=0.6, label=level)
    ax.axvline(1.0, color="k", ls="--"); ax.set_xscale("log"); ax.set_title(f"{arm_name}: alpha, nominal design")
    ax.set_xlabel("||I - Lambda^-1 Lambda_hat||"); ax.legend(fontsize=7)
plt.tight_layout(); plt.show()"""),
    md("""## Is (3.79) `rho >= ||Gamma_hat - Gamma||` enough?

At `e -> 0`, `xi_dd^d = 0` the direction of `w = rho u/||u||` is free, so we evaluate (3.78)
for a few unit directions d and record `||eta||` and `d^T eta` (`dV/dt = -e^T P e + 2||u||(d^T eta - rho)`).
The book gain keeps `||eta|| <= rho`; the thesis gain does not, and `dV/dt > 0` there."""),
    code("""uset, est, b, g = results["panda", "links 5%", "nominal"]
x = sobol_points(uset.dim, 0, 2048, seed=5)   # fresh points, not the sweep's
rho0 = book_gain(b.alpha.refined, 0.0, 0.0, 0.0, b.B_M.refined, b.phi.refined)  # at e = 0, xi_dd^d = 0
for label, rho in (("book", rho0), ("(3.79)", g.thesis)):
    c = eta_check(uset, est, x, rho)
    print(f"rho {label:7s} = {rho:9.3f}: ||eta|| > rho at {np.mean(c.eta_norm > rho)*100:5.1f}% of 2048 states, "
          f"d^T eta > rho (dV/dt > 0) at {np.mean(c.drift > rho)*100:5.1f}%, max ||eta||/rho = {np.max(c.eta_norm)/rho:.2f}")
    if label == "book":
        assert np.all(c.eta_norm <= rho * (1 + 1e-9))
    else:
        assert np.any(c.drift > rho)"""),
    md("""## Robust tracking of one true Panda: ||eta(t)|| against rho, error against its ultimate bound

True arm: Panda with 5% link errors; controller: nominal model, `K_P = 100 I`, `K_D = 20 I`,
`P = diag(K_P, I)` (the sliding surface `u = 0` is then `xi_tilde_dot + 10 xi_tilde = 0`; with
`P = I` it is `xi_tilde_dot + 0.2 xi_tilde = 0` and the high-gain layer makes the loop sluggish).
RK4 at 0.5 ms with the torque held per step; rho is the book condition at the current ||e||."""),
    code("""uset, est, b, g = results["panda", "links 5%", "nominal"]
true = uset.ends[0]
P = block_diag(KP, np.eye(7))
rho_e = lambda e: book_gain(b.alpha.refined, Q_M, gain_norm(KP, KD), e, b.B_M.refined, b.phi.refined)
runs = {}
for label, rho, eps in (("book, boundary layer eps=0.05", rho_e, 0.05), ("(3.79) rho = Phi, eps=0.05", g.thesis, 0.05),
                        ("PD only (rho = 0)", 0.0, None), ("book, discontinuous", rho_e, None)):
    c = RobustTracker(est, KP, KD, rho, P=P, epsilon=eps)
    r = simulate_tracking(true, c, TRAJ, duration=1.5, dt=5e-4, q0=TRAJ(0.0)[0] + 0.01)
    runs[label] = (c, r)
    pred = c.ultimate_bound(r.rho.max())
    sat = np.max(np.abs(r.tau) / true.effort_limit)
    print(f"{label:32s} max||eta|| {r.eta_norm.max():8.3f}  rho in [{r.rho.min():.3g}, {r.rho.max():.3g}]  "
          f"ultimate ||e|| (t>=0.75 s) {r.ultimate(0.75):.2e}  predicted {pred:.3g}  max|tau|/limit {sat:.2f}")
c, r = runs["book, boundary layer eps=0.05"]
assert np.all(r.eta_norm <= r.rho) and r.ultimate(0.75) <= c.ultimate_bound(r.rho.max())
assert r.ultimate(0.75) < runs["PD only (rho = 0)"][1].ultimate(0.75)

fig, axes = plt.subplots(1, 2, figsize=(12, 3.2))
for label, (c, r) in runs.items():
    axes[0].semilogy(r.t, r.eta_norm, label=f"||eta||, {label}")
    axes[1].semilogy(r.t, r.e_norm, label=label)
axes[0].semilogy(r.t, runs["book, boundary layer eps=0.05"][1].rho, "k--", label="rho (book)")
axes[0].set_xlabel("t [s]"); axes[0].legend(fontsize=6); axes[0].set_title("||eta(t)|| (3.77) vs rho")
axes[1].axhline(runs["book, boundary layer eps=0.05"][0].ultimate_bound(r.rho.max()), color="k", ls="--", label="predicted bound")
axes[1].set_xlabel("t [s]"); axes[1].legend(fontsize=6); axes[1].set_title("||(xi_tilde, xi_tilde_dot)||")
plt.tight_layout(); plt.show()"""),
    md("""The realized `||eta(t)||` along a smooth trajectory is far below the worst case that rho covers,
and the predicted ultimate bound (a Lyapunov estimate through `sqrt(cond Q)`) is orders of
magnitude above the observed error. The discontinuous law chatters at the sampling rate and
demands torques beyond the Panda's limits (max|tau|/limit > 1); the boundary layer does not."""),
    md("## Task space (3.80)-(3.82): `||h_tilde|| <= ||J_bar^T Lambda|| rho` over `sigma_min(J) >= s`"),
    code("""s = np.array([0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002])
fig, ax = plt.subplots(figsize=(6, 3.2))
ts = {}
for arm_name, arm in ARMS.items():
    uset, est, b, g = results[arm_name, "links 5%", "nominal"]
    ts[arm_name] = tb = task_space_bound(uset.ends[0], g.book, s, n_samples=1024)
    ax.loglog(s, tb.h_bound, "o-", label=f"{arm_name} (rho = {g.book:.3g})")
    print(f"{arm_name:12s} rho {g.book:8.4g} rad/s^2; sup ||h_tilde|| over sigma_min(J) >= s "
          f"({tb.n_samples} samples): " + ", ".join(f"s={si:g}: {h:.3g}" for si, h in zip(s, tb.h_bound)))
    assert np.all(np.diff(tb.h_bound) >= 0)
ax.set_xlabel("s (lower bound of sigma_min(J))"); ax.set_ylabel("bound of ||h_tilde|| [N, N m]"); ax.legend(fontsize=7)
plt.tight_layout(); plt.show()"""),
    md("""## Theorem 7: object pose bound of the dual-Panda beam held by estimated models

The beam of section 3.4.1 (`robots/dual_panda_beam.toml`), both "true" Pandas with 5% link
errors (seeds 10, 11), each controller with the nominal model: `tau_i = Gamma_hat_i +
J_i^T (W_i + F_i) + N_hat_i^T tau_null` with the experiment's k, d, kappa, delta (no force
sensor, so the EE inertias in (3.36) are the arms' own `M^Lambda_i`; see
`coop_pin.robust.cooperative`, M from `robust.objectbound.hold_dynamics`, D, K and the bound
from `coop_pin.analysis`). The disturbance is `h_tilde_i = J_bar_i^T (Gamma_hat_i - Gamma_i)`
(3.81); (3.83) gives the static error `K^-1 G h_tilde` and Theorem 7's ultimate bound through
the peak-to-peak gains of (3.83). Three disturbance bounds: the torque error at the pose
(+10%), its supremum over the joint box at rest (Sobol sweep), and the latter plus a given
`||h_tilde_o|| = 5 N`."""),
    code("""import pinocchio as pin
from coop_pin.scenario import load_scenario
from coop_pin.simulate import simulate
from coop_pin.robust import perturbed
from coop_pin.analysis import net_disturbance_bound
from coop_pin.robust.objectbound import EXPERIMENT_3_4_1, peak_gains
from coop_pin.robust.cooperative import (ComplianceHold, disturbance_bounds, hold_linearization,
                                         static_disturbance, static_pose_error, with_arms)

nominal = load_scenario("../robots/dual_panda_beam.toml")
true_arms = [perturbed(a, link_mass_scale=0.05, link_inertia_scale=0.05, seed=10 + i) for i, a in enumerate(nominal.arms)]
true = with_arms(nominal, true_arms)
ctrl = ComplianceHold.at_rest(nominal, nominal.arms, EXPERIMENT_3_4_1)
traj = simulate(true, true.q0, [np.zeros(7)] * 2, ctrl, duration=2.5, dt=5e-3)
wMo0 = nominal.object_pose0
dp = traj.object_pose[:, :3] - wMo0.translation
dth = np.array([pin.log3(pin.XYZQUATToSE3(x).rotation @ wMo0.rotation.T) for x in traj.object_pose])

lin = hold_linearization(true, EXPERIMENT_3_4_1)
r = nominal.grasp_vectors(wMo0)
h = static_disturbance(true_arms, nominal.arms, nominal.q0)
dx = static_pose_error(lin, r, h)
print("h_tilde_i at rest [f (N); t (N m)]:"); print(np.round(h, 4))
print(f"static error K^-1 G h_tilde: dp = {np.round(dx[:3] * 1e3, 4)} mm, dtheta = {np.round(dx[3:] * 1e3, 4)} mrad")
print(f"simulated at t = {traj.t[-1]:.1f} s: dp = {np.round(dp[-1] * 1e3, 4)} mm, dtheta = {np.round(dth[-1] * 1e3, 4)} mrad")
assert np.linalg.norm(dp[-1] - dx[:3]) < 0.05 * np.linalg.norm(dx[:3])
gains = peak_gains(lin)
print("peak-to-peak gains of (3.83) [[m/N, m/(N m)], [rad/N, rad/(N m)]]:", np.round(gains.g, 6))

zero = np.zeros(7)
phi_local = [1.1 * np.linalg.norm(e.nonlinear_effects(q, zero) - a.nonlinear_effects(q, zero))
             for a, e, q in zip(true_arms, nominal.arms, nominal.q0)]
phi_box = [sweep_bounds(UncertainSet(a, (0, 0), link_error=0.05, seed=10 + i, velocity_fraction=0.0),
                        nominal_estimate(a), N, n_starts=1).phi.refined for i, a in enumerate(nominal.arms)]
obs_p, obs_r = np.linalg.norm(dp, axis=1).max(), np.linalg.norm(dth, axis=1).max()
for label, phis, f_o in (("torque error at the pose +10%", phi_local, 0.0),
                         (f"sup over joint box at rest ({N} samples)", phi_box, 0.0),
                         ("same + ||h_tilde_o|| = 5 N", phi_box, 5.0)):
    fb = [disturbance_bounds(a, q, p) for a, q, p in zip(true_arms, nominal.q0, phis)]
    F, T = net_disturbance_bound(r, [f for f, _ in fb], [t for _, t in fb], object_force=f_o)
    bp, br = gains.bound(F, T)
    print(f"{label:40s} Phi_i = {np.round(phis, 3)} N m -> F {F:6.2f} N, T {T:6.2f} N m -> "
          f"||dp|| <= {bp * 1e3:7.2f} mm, ||dtheta|| <= {br * 1e3:7.2f} mrad")
    assert obs_p <= bp and obs_r <= br
print(f"observed max ||dp|| = {obs_p * 1e3:.3f} mm, max ||dtheta|| = {obs_r * 1e3:.3f} mrad (h_tilde_o = 0)")
fig, ax = plt.subplots(figsize=(6, 3))
ax.plot(traj.t, np.linalg.norm(dp, axis=1) * 1e3, label="||dp(t)|| simulated")
ax.axhline(np.linalg.norm(dx[:3]) * 1e3, color="k", ls=":", label="||K^-1 G h_tilde|| (position)")
ax.set_xlabel("t [s]"); ax.set_ylabel("mm"); ax.legend(fontsize=7); plt.tight_layout(); plt.show()"""),
    md("""### The thesis' controller: position-based impedance with feedback linearization

The same true arms under `coop_pin.control`'s position-based impedance (2.11) + (2.17) + (2.5)/(2.7)
(virtual masses m_i = 10 kg, J_i = 0.5 kg m^2, inner joint PD K_P = 1000, 1 kHz), every arm
linearized with its nominal model. Theorem 7 is evaluated with Theorem 5's M (virtual masses)
and the same h_tilde bounds; the stiff inner loop absorbs most of the model error, so the
bound (which treats it as a wrench entering (2.11)) is far from tight."""),
    code("""from coop_pin.analysis import apparent_dynamics
from coop_pin.control.experiment import LoopSettings, pose_errors, run_task
from coop_pin.tasks import make_task

res = run_task(true, make_task("hold", wMo0), 2.0, LoopSettings(), models=list(nominal.arms), record_every=10)
dp_pbi, dth_pbi = pose_errors(res)
J_o = wMo0.rotation @ nominal.object.inertia @ wMo0.rotation.T
thesis_dyn = apparent_dynamics(r, [10.0] * 2, [0.5 * np.eye(3)] * 2, [180.0] * 2, [10.0] * 2, [300.0] * 2, [50.0] * 2,
                               nominal.object.mass, J_o)
fb = [disturbance_bounds(a, q, p) for a, q, p in zip(true_arms, nominal.q0, phi_local)]
F, T = net_disturbance_bound(r, [f for f, _ in fb], [t for _, t in fb])
bp, br = peak_gains(thesis_dyn).bound(F, T)
print(f"position-based impedance, nominal models: max ||dp|| = {dp_pbi.max() * 1e3:.3f} mm, "
      f"max angle = {dth_pbi.max() * 1e3:.3f} mrad; Theorem 7 bound (M of (3.36), F {F:.2f} N, T {T:.2f} N m): "
      f"{bp * 1e3:.2f} mm, {br * 1e3:.2f} mrad")
assert dp_pbi.max() <= bp and dth_pbi.max() <= br"""),
]
nb = nbf.v4.new_notebook(cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3",
                                                              "language": "python"}})
nbf.write(nb, Path(__file__).with_name("05_lemma3_bounds.ipynb"))
