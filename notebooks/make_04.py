"""Writes 04_internal_wrenches_and_impedance.ipynb (no outputs): python make_04.py"""

import nbformat as nbf

cells = []
md = lambda s: cells.append(nbf.v4.new_markdown_cell(s))
code = lambda s: cells.append(nbf.v4.new_code_cell(s))

md("""# Internal wrenches, load distribution and apparent object impedance (thesis chapter 3)

Examples 2-5 of chapter 3, the nominal apparent impedance of the two-arm beam experiment of
Section 3.4.1 against a grey-box identification in simulation, and the stability results
(Lemma 2, Theorems 6 and 7). Every check is asserted in code. Equation numbers refer to the
thesis; where the printed formula is wrong the README errata say what is implemented.

The simulations here use the thesis' own task-space model of Theorem 5 (object plus impedance
end effectors with ideal feedback linearization, `coop_pin.analysis.TaskSpaceModel`), not the
joint-space arm simulator.""")
code("""import numpy as np
import pinocchio as pin
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from scipy.linalg import block_diag

from coop_pin.grasp import grasp_matrix
from coop_pin.analysis import (internal_wrenches, classical_internal_wrenches, load_distribution,
                               moore_penrose, weighted_centre, apparent_dynamics, commutation_residual,
                               experiment_3_4_1, simulate_task_space, energy_balance, ultimate_bound,
                               fit_second_order, fit_object_impedance, push_disturbance)
np.set_printoptions(precision=4, suppress=True)""")

md("""## 1. Internal wrenches (3.10) versus the classical decomposition (3.15)

**Example 3** (Fig. 3.3): two end effectors at the same point push an object with 10 N using the
weights m*_1 = 3 kg, m*_2 = 7 kg. The classical decomposition with the Moore-Penrose inverse
reports ±2 N of internal force; Definition 1 evaluated by (3.10) on the end effectors' own
(compatible) accelerations reports none.""")
code("""r = np.zeros((2, 3))
m_star, J_star = np.array([3.0, 7.0]), np.tile(np.eye(3), (2, 1, 1))
h_bar = load_distribution(r, m_star, J_star) @ np.array([10.0, 0, 0, 0, 0, 0])
M_star = np.array([block_diag(m * np.eye(3), np.eye(3)) for m in m_star])
xdd = np.concatenate([np.linalg.solve(M, h) for M, h in zip(M_star, h_bar.reshape(2, 6))])
classical = classical_internal_wrenches(r, h_bar)
physical = internal_wrenches(r, M_star, xdd, np.zeros(3))
print("forces on the object    ", h_bar[[0, 6]], "N")
print("(3.15) with pinv(G)     ", classical[[0, 6]], "N")
print("(3.10), Definition 1    ", physical[[0, 6]], "N")
assert np.allclose(h_bar[[0, 6]], [3, 7]) and np.allclose(classical[[0, 6]], [-2, 2])
assert np.abs(physical).max() < 1e-12""")
md("""**Example 2**: opposite commanded accelerations (a squeeze) produce internal wrenches
h_1 = -m a, h_2 = +m a (2.57), which lie in Ker(G) (Theorem 2).""")
code("""r = np.array([[-0.5, 0, 0], [0.5, 0, 0]])
M = np.tile(np.diag([2.0, 2, 2, 1, 1, 1]), (2, 1, 1))
xdd = np.zeros(12); xdd[0], xdd[6] = 0.7, -0.7
h_int = internal_wrenches(r, M, xdd, np.zeros(3))
print("h_int x-forces:", h_int[[0, 6]], " |G h_int| =", np.linalg.norm(grasp_matrix(r) @ h_int))
assert np.allclose(h_int[[0, 6]], [-1.4, 1.4]) and np.linalg.norm(grasp_matrix(r) @ h_int) < 1e-12""")

md("""## 2. Load distribution (3.17) and the Moore-Penrose inverse (3.25)

**Example 4** (Fig. 3.4, |r_i| = L = 1 m, τ = 1 N m about z): (3.30) with G†, (3.31) with
m*_i = 4, J*_i = I.""")
code("""r = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
h_o = np.array([0, 0, 0, 0, 0, 1.0])
mp = moore_penrose(r) @ h_o
gm = load_distribution(r, [4.0, 4.0], np.tile(np.eye(3), (2, 1, 1))) @ h_o
print("            f1y     f2y     t1z     t2z")
print("(3.30) G^+ ", mp[[1, 7, 5, 11]])
print("(3.31) G_M^+", gm[[1, 7, 5, 11]])
assert np.allclose(mp[[1, 7, 5, 11]], [-0.25, 0.25, 0.25, 0.25])
assert np.allclose(gm[[1, 7, 5, 11]], [-0.4, 0.4, 0.1, 0.1])""")
md("""On a random three-dimensional geometry the implemented G_M^+ is a right inverse of G and
`moore_penrose` equals `numpy.linalg.pinv`; the printed order `J_o*^-1 S(r_i)^T` is not
(README errata). Examples 3 and 4 cannot show the difference: there the factors commute.""")
code("""rng = np.random.default_rng(0)
r = rng.normal(size=(4, 3)); m_star = rng.uniform(1, 5, 4)
r = r - weighted_centre(r, m_star)          # (3.20) holds about the weighted centre
J_star = np.array([np.diag(rng.uniform(0.5, 2, 3)) for _ in range(4)])
G, Gp = grasp_matrix(r), load_distribution(r, m_star, J_star)
S = pin.skew
J_o = J_star.sum(0) + sum(m * S(ri) @ S(ri).T for m, ri in zip(m_star, r))
printed = np.vstack([np.block([[m / m_star.sum() * np.eye(3), m * np.linalg.inv(J_o) @ S(ri).T],
                               [np.zeros((3, 3)), Ji @ np.linalg.inv(J_o)]]) for m, ri, Ji in zip(m_star, r, J_star)])
print("max |G G_M^+ - I| implemented:", np.abs(G @ Gp - np.eye(6)).max(), " printed:", np.abs(G @ printed - np.eye(6)).max())
print("max |moore_penrose - pinv|    :", np.abs(moore_penrose(r + 0.3) - np.linalg.pinv(grasp_matrix(r + 0.3))).max())
assert np.abs(G @ Gp - np.eye(6)).max() < 1e-12 and np.abs(G @ printed - np.eye(6)).max() > 1e-2""")

md("""## 3. Apparent object dynamics (Theorem 5)

**Example 5**: k_i = 100 N/m, κ_i = 100 N m/rad, ^o r = ±(1, 0, 0) m gives a translational
stiffness 200 N/m and a rotational stiffness (200, 400, 400) N m/rad.""")
code("""ex5 = apparent_dynamics(np.array([[1.0, 0, 0], [-1.0, 0, 0]]), m=[1, 1], J=np.tile(np.eye(3), (2, 1, 1)),
                        d=[1, 1], delta=[1, 1], k=[100, 100], kappa=[100, 100], m_o=1.0, J_o=np.eye(3))
print(ex5.K)
assert np.allclose(ex5.K, np.diag([200, 200, 200, 200, 400, 400]))""")
md("""**Section 3.4.1**: the nominal values (3.54), (3.57) and (3.59) follow from the experiment's
gains (object inertia diag(0.055, 0, 0.055) kg m², the values the printed 4.255 and 1 kg m² imply).""")
code("""model = experiment_3_4_1()
nominal = model.linearization()
for name in "MDK":
    print(name, np.diag(getattr(nominal, name)))
assert np.allclose(np.diag(nominal.M), [21.75] * 3 + [4.255, 1.0, 4.255])
assert np.allclose(np.diag(nominal.D), [360] * 3 + [77.6, 20.0, 77.6])
assert np.allclose(np.diag(nominal.K), [600] * 3 + [196, 100, 196])""")
md("""**Commutation** D M⁻¹ K = K M⁻¹ D, used in the proof of Theorem 7, holds for the symmetric,
homogeneous experiment but not in general. (Theorem 7's conclusion does not need it: M, D and
K are symmetric positive definite, so (3.83) is exponentially stable anyway.)""")
code("""E = dict(m=model.m, J=model.J, d=model.d, delta=model.delta, k=model.k, kappa=model.kappa, m_o=model.m_o)
Rx = pin.exp3(np.array([0.3, 0, 0]))
cases = {
    "experiment (symmetric, homogeneous)": apparent_dynamics(model.o_r, **E, J_o=model.o_J_o),
    "k = (300, 600) N/m": apparent_dynamics(model.o_r, **{**E, "k": [300.0, 600.0]}, J_o=model.o_J_o),
    "asymmetric grasp": apparent_dynamics(np.array([[0, -0.4, 0], [0.1, 0.6, 0.05]]), **E, J_o=model.o_J_o),
    "tilted object inertia": apparent_dynamics(model.o_r, **E, J_o=Rx @ np.diag([0.5, 0.1, 0.3]) @ Rx.T),
}
for name, dyn in cases.items():
    print(f"{name:38s} |DM^-1K - KM^-1D| / |DM^-1K| = {commutation_residual(dyn):.2e}")
assert commutation_residual(cases["experiment (symmetric, homogeneous)"]) < 1e-14
assert min(commutation_residual(d) for n, d in cases.items() if not n.startswith("experiment")) > 1e-3""")

md("""## 4. Identification as in 3.4.1, in simulation

A recorded-push-like disturbance (filtered noise, 15 N / 2 N m standard deviation) drives the
task-space model of the experiment; an output-error grey-box fit (like `greyest`) of (3.53),
(3.56) and the decoupled (3.83) is compared with the nominal values, without and with sensor
noise (F/T 0.3 N / 0.02 N m, motion capture 0.2 mm / 1 mrad). The thesis' own estimates from
the real experiment are (3.55), (3.58) and (3.60).""")
code("""dt, T = 0.004, 5.0
W = push_disturbance(T, dt, 15.0, 2.0, seed=11)
traj = simulate_task_space(model, model.wMo_eq, np.zeros(6), lambda t: W[int(round(t / dt))], dt, T)
rng = np.random.default_rng(2)
wn = traj.wrench + rng.normal(size=traj.wrench.shape) * np.array([0.3] * 3 + [0.02] * 3)
en = traj.error + rng.normal(size=traj.error.shape) * np.array([2e-4] * 3 + [1e-3] * 3)
clean, noisy = fit_object_impedance(traj.t, traj.wrench, traj.error), fit_object_impedance(traj.t, wn, en)
thesis = {"M": [25.8] * 3 + [2.8, 0.45, 2.8], "D": [485] * 3 + [73, 19, 73], "K": [820] * 3 + [148, 78, 148]}
labels = ["x", "y", "z", "rx", "ry", "rz"]
print(f"{'':4s}{'axis':>5s}{'nominal':>10s}{'no noise':>10s}{'noise':>10s}{'thesis (3.60)':>15s}")
for name in "MDK":
    for a in range(6):
        vals = [np.diag(getattr(x, name))[a] for x in (nominal, clean.dynamics, noisy.dynamics)]
        print(f"{name:4s}{labels[a]:>5s}" + "".join(f"{v:10.3f}" for v in vals) + f"{thesis[name][a]:15.2f}")
    rel = np.abs(np.diag(getattr(clean.dynamics, name)) / np.diag(getattr(nominal, name)) - 1)
    assert rel.max() < 0.05, (name, rel)
x_only = fit_second_order(traj.t, traj.wrench[:, 0], traj.error[:, 0])
print("(3.53) x only:", round(x_only.mass, 3), round(x_only.damping, 2), round(x_only.stiffness, 2), " mse", x_only.mse)""")
code("""fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
ax[0].plot(traj.t, wn[:, 0], lw=0.6, label="f_x measured"); ax[0].set_ylabel("N"); ax[0].legend()
ax[1].plot(traj.t, en[:, 0] * 1e3, lw=0.6, label="p_x measured")
p_hat = noisy.translation.response(wn[:, 0], dt)
ax[1].plot(traj.t, p_hat * 1e3, "--", label="model (3.53), identified"); ax[1].set_ylabel("mm")
ax[1].set_xlabel("t [s]"); ax[1].legend(); fig.tight_layout()""")

md("""The same push on the simulated dual-Panda beam: impedance-controlled arms (the control
package's position-based impedance with the thesis gains, 2 kHz, joint gain K_P = 1e5 so that
Assumption 1 nearly holds), an x push of 10 N for 1.5 s. The scenario's beam has
J_o = 0.146 kg m², the translational nominal values are those of (3.54).""")
code("""from coop_pin import load_scenario
from coop_pin.analysis import push_arms
from coop_pin.control.experiment import LoopSettings
beam = load_scenario("../robots/dual_panda_beam.toml")
rate = 2000.0
Wx = push_disturbance(1.5, 1 / rate, 10.0, 1.0, seed=0, axes=[0])
rec = push_arms(beam, Wx, rate, LoopSettings(kp=1e5))
arm_fit = fit_second_order(rec.t, rec.wrench[:, 0], rec.pose_error[:, 0])
print(f"(3.53) on the arms: m* {arm_fit.mass:.2f} kg, d* {arm_fit.damping:.1f} N s/m, k* {arm_fit.stiffness:.1f} N/m"
      f"  (nominal 21.75, 360, 600; thesis (3.55): 21.5, 384, 630)")
assert abs(arm_fit.mass / 21.75 - 1) < 0.05 and abs(arm_fit.damping / 360 - 1) < 0.05 and abs(arm_fit.stiffness / 600 - 1) < 0.05""")

md("""For an asymmetric, heterogeneous three-arm grasp (3.83) is coupled (Theorem 5, Example 6):
the (3.59) structure cannot represent it, an equation-error fit of symmetric 6 x 6 matrices
(`fit_coupled_impedance`) recovers it.""")
code("""from coop_pin.analysis import TaskSpaceModel, fit_coupled_impedance
asym = TaskSpaceModel(o_r=np.array([[0.3, -0.2, 0.1], [-0.25, 0.3, 0.0], [0.05, 0.1, -0.3]]),
                      m=np.array([8.0, 5.0, 3.0]), J=np.array([np.diag([0.3, 0.4, 0.5])] * 3),
                      d=np.array([150.0, 80.0, 60.0]), delta=np.array([8.0, 5.0, 4.0]),
                      k=np.array([400.0, 250.0, 150.0]), kappa=np.array([40.0, 30.0, 20.0]),
                      m_o=2.0, o_J_o=np.diag([0.05, 0.08, 0.1]))
Wa = push_disturbance(4.0, dt, 15.0, 2.0, seed=4)
ta = simulate_task_space(asym, asym.wMo_eq, np.zeros(6), lambda t: Wa[int(round(t / dt))], dt, 4.0)
lin = asym.linearization()
coupled = fit_coupled_impedance(ta.t, ta.wrench, ta.error)
decoupled = fit_object_impedance(ta.t, ta.wrench, ta.error).dynamics
print("K of Theorem 5:"); print(lin.K.round(1))
for name in "MDK":
    err = [np.linalg.norm(getattr(f, name) - getattr(lin, name)) / np.linalg.norm(getattr(lin, name)) for f in (coupled, decoupled)]
    print(f"{name}: relative error coupled fit {err[0]:.4f}, (3.59)-structured fit {err[1]:.3f}")
    assert err[0] < 0.02 and err[1] > 0.05""")

md("""## 5. Stability

**Lemma 2**: along a trajectory driven by a disturbance, the storage function (3.64) changes by
the supplied minus the dissipated energy (3.68), so V(t) - V(0) ≤ ∫ẋᵀh̃ dt.
**Theorem 6**: from a random offset without disturbance V decreases and the pose error vanishes.
**Theorem 7**: for |f| ≤ 8 N, |t| ≤ 1 N m the linearization (3.83) gives an ultimate bound
that the nonlinear simulation respects.""")
code("""eb = energy_balance(traj)
free = simulate_task_space(model, pin.SE3(pin.exp3(np.array([0.4, -0.8, 0.6])), np.array([0.1, -0.05, 0.08])),
                           np.zeros(6), None, dt, 3.0)
ub = ultimate_bound(nominal, 8.0, 1.0)
rng = np.random.default_rng(5)
dirs = rng.normal(size=(400, 2, 3)); dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
bounded = simulate_task_space(model, model.wMo_eq, np.zeros(6),
                              lambda t: np.concatenate([8.0 * dirs[int(t / 0.15), 0], 1.0 * dirs[int(t / 0.15), 1]]), dt, 4.0)
dp = np.linalg.norm(bounded.error[:, :3], axis=1); dth = np.linalg.norm(bounded.error[:, 3:], axis=1)
print(f"Lemma 2: max |V - V0 - supplied + dissipated| = {np.abs(eb.residual).max():.2e} J (supplied up to {eb.supplied.max():.2f} J)")
print(f"Theorem 6: |dx| {np.linalg.norm(free.error[0]):.3f} -> {np.linalg.norm(free.error[-1]):.2e}")
print(f"Theorem 7: bound |dp| <= {ub.position*1e3:.2f} mm, |dtheta| <= {ub.rotation*1e3:.2f} mrad;"
      f" simulated max {dp.max()*1e3:.2f} mm, {dth.max()*1e3:.2f} mrad")
assert np.abs(eb.residual).max() < 1e-6 * eb.supplied.max() and np.all(eb.storage_change <= eb.supplied + 1e-9)
assert np.all(np.diff(free.storage) <= 1e-12) and np.linalg.norm(free.error[-1]) < 1e-2 * np.linalg.norm(free.error[0])
assert dp.max() <= ub.position and dth.max() <= ub.rotation""")
code("""fig, ax = plt.subplots(1, 3, figsize=(13, 3.5))
ax[0].plot(traj.t, eb.storage_change, label="V(t) - V(0)"); ax[0].plot(traj.t, eb.supplied, "--", label="supplied")
ax[0].plot(traj.t, eb.dissipated, ":", label="dissipated"); ax[0].set_title("Lemma 2"); ax[0].set_xlabel("t [s]"); ax[0].legend()
ax[1].semilogy(free.t, free.storage); ax[1].set_title("Theorem 6: V(t) from an offset"); ax[1].set_xlabel("t [s]")
ax[2].plot(bounded.t, dp * 1e3, label="|dp| [mm]"); ax[2].axhline(ub.position * 1e3, color="C0", ls="--")
ax[2].plot(bounded.t, dth * 1e3, label="|dθ| [mrad]"); ax[2].axhline(ub.rotation * 1e3, color="C1", ls="--")
ax[2].set_title("Theorem 7: ultimate bound (dashed)"); ax[2].set_xlabel("t [s]"); ax[2].legend(); fig.tight_layout()""")

nb = nbf.v4.new_notebook(cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}})
nbf.write(nb, "04_internal_wrenches_and_impedance.ipynb")
