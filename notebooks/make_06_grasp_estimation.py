"""Writes notebooks/06_grasp_estimation.ipynb (without outputs): `python notebooks/make_06_grasp_estimation.py`."""
from pathlib import Path

import nbformat as nbf
nb = nbf.v4.new_notebook()
cells = []
md = lambda s: cells.append(nbf.v4.new_markdown_cell(s))
code = lambda s: cells.append(nbf.v4.new_code_cell(s))

md("""# 06 — Uncertain kinematic grasp parameters: effect, identifiability, adaptive estimation

Chapter 4 of the thesis. Part 1 redraws Figures 4.8-4.12 of the planar example of 4.4.5
((4.81)-(4.89), N = 3) from simulation and compares three estimators:

* `"thesis"`: the unit-vector law (4.78) exactly as printed (sign included),
* `"thesis-phi"`: the angle law (4.57)-(4.58) exactly as printed,
* `"corrected"`: (4.78) with the sign of its prediction error corrected, the scheme the thesis' figures must come from,
* `"ls"` (default of `AdaptiveCooperation.run`): least squares (A.9)/(A.13) on the joint velocity regression of
  `(u_1j, r_1j)` behind Proposition 4.

Part 2 shows *why* the force-driven law stalls (its regressor is made of the forces, which vanish), with
the PE measure (A.12) over time. Part 3 is the SE(3) effect of biased grasps (4.8)-(4.13) on the dual-Panda beam
and the SE(3) excitation conditions of Propositions 2/3. Everything runs headless and asserts its checks.""")

code("""import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import io
from IPython.display import Image, display

def show(fig):
    # embed a figure as PNG: the Agg backend draws nothing inline by itself
    buf = io.BytesIO(); fig.savefig(buf, format="png", dpi=80); plt.close(fig); display(Image(buf.getvalue()))

from coop_pin.planar import AdaptiveCooperation, velocity_regressor, force_matrix
from coop_pin.planar.metrics import convergence
from coop_pin.excitation import pe_measure

R_TRUE = np.array([[1.0, 0.0], [0.5, -0.86]]); PHI_TRUE = np.array([np.pi, np.pi / 2])   # (4.81), (4.82)
R_HAT0 = np.array([[1.0, 0.0], [0.5, -1.0]])                                              # (4.83), (4.84)
C = np.diag([0.01, 0.01, 0.01]); K_U, K_R = 10.0, 100.0                                   # (4.88), (4.89)
GOAL, T_SIM, DT = np.array([2.0, 1.0, np.pi / 2]), 10.0, 0.01   # recording interval; LSODA adapts the step (the force law (4.78) is stiff)                             # (4.87)

def example(bias):
    return AdaptiveCooperation(R_TRUE, PHI_TRUE, R_HAT0, PHI_TRUE + [0.0, bias], C, K_U, K_R)

sim = example(0.3)                      # (4.84) prints +0.3 rad; the text of Fig. 4.10 says +0.5 rad
runs = {"no adaptation": sim.run(GOAL / T_SIM, T_SIM, DT, adapt=False),
        "corrected": sim.run(GOAL / T_SIM, T_SIM, DT, estimator="corrected"),
        "ls": sim.run(GOAL / T_SIM, T_SIM, DT, estimator="ls"),
        "corrected, bias 0.5 rad": example(0.5).run(GOAL / T_SIM, T_SIM, DT, estimator="corrected"),
        "thesis-phi (4.57)": sim.run(GOAL / T_SIM, T_SIM, DT, estimator="thesis-phi"),
        "ls, bias 0.5 rad": example(0.5).run(GOAL / T_SIM, T_SIM, DT, estimator="ls")}
printed = sim.run(GOAL / T_SIM, 0.03, 1e-3, estimator="thesis")   # the printed law, first 30 ms""")

code("""def draw_trajectory(ax, run, title):
    p = run.ee_poses
    for i, c in enumerate("bgr"):
        ax.plot(p[:, i, 0], p[:, i, 1], c, lw=1, label=f"EE {i + 1}")
    for k in (0, -1):
        tri = np.vstack([p[k, :, :2], p[k, :1, :2]])
        ax.fill(tri[:, 0], tri[:, 1], color="0.8", alpha=0.6)
    ax.plot(*p[-1, 0, :2], "bo", ms=5)
    ax.plot(*GOAL[:2], "kx", ms=10, label="goal of EE 1 (4.87)")
    ax.set_aspect("equal"); ax.set_title(title); ax.set_xlabel("x [m]"); ax.set_ylabel("y [m]"); ax.legend(fontsize=7)

def draw_forces(ax, run, title):
    for i, c in enumerate("bgr"):
        ax.plot(run.t, run.forces[:, i, 0], c + "-", lw=1, label=f"$f_{{{i + 1},x}}$")
        ax.plot(run.t, run.forces[:, i, 1], c + "--", lw=1, label=f"$f_{{{i + 1},y}}$")
    ax.set_title(title); ax.set_xlabel("t [s]"); ax.set_ylabel("force in own EE frame [N]"); ax.legend(fontsize=6, ncol=3)

fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
draw_trajectory(ax[0], runs["no adaptation"], "Fig. 4.8: no adaptation")
draw_forces(ax[1], runs["no adaptation"], "Fig. 4.9: forces, no adaptation")
fig.tight_layout(); show(fig)
c0 = convergence(runs["no adaptation"], GOAL)
print(f"no adaptation: EE 1 ends at {runs['no adaptation'].object_pose[-1].round(3)}, misses the goal by "
      f"{c0.goal_miss[0]:.3f} m and {c0.goal_miss[1]:+.4f} rad; final |f_i| = {np.linalg.norm(runs['no adaptation'].forces[-1], axis=1).round(2)} N")
assert c0.goal_miss[0] > 0.2 and c0.goal_miss[1] > 0, "thesis: goal missed, rotation greater than pi/2"
assert np.linalg.norm(runs["no adaptation"].forces[-1, 1]) > 0.5, "thesis: EE 2's force non-zero although only EE 3 is biased\"""")

code("""fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
for name, style in (("corrected", "C1"), ("ls", "C0"), ("ls, bias 0.5 rad", "C2")):
    run = runs[name]
    ax[0].plot(run.t, run.phi_error[:, 1], style, label=name)
    ax[1].plot(run.t, run.r_error[:, 0, 0], style, label=f"{name}: x"); ax[1].plot(run.t, run.r_error[:, 0, 1], style + "--", label=f"{name}: y")
    ax[2].plot(run.t, run.r_error[:, 1, 0], style, label=f"{name}: x"); ax[2].plot(run.t, run.r_error[:, 1, 1], style + "--", label=f"{name}: y")
ax[0].set_ylabel(r"$\\tilde\\varphi_{13}$ [rad]"); ax[1].set_ylabel(r"$\\tilde r_{12}$ [m]"); ax[2].set_ylabel(r"$\\tilde r_{13}$ [m]")
ax[2].set_xlabel("t [s]"); ax[0].set_title("Fig. 4.10: estimation errors"); [a.legend(fontsize=6, ncol=3) for a in ax]
fig.tight_layout(); show(fig)""")

code("""fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
draw_forces(ax[0], runs["ls"], "Fig. 4.11: forces with adaptation (ls)")
draw_trajectory(ax[1], runs["ls"], "Fig. 4.12: with adaptation (ls)")
fig.tight_layout(); show(fig)""")

md("""### Convergence times next to the thesis

Settling time = first time after which the error stays below 1 cm / 0.01 rad / 0.1 N (`inf`: not within 10 s).
The thesis reports (text of Fig. 4.10-4.12): phi_tilde_13 "drops quickly" to zero, r_tilde_12 "remains close to zero",
r_tilde_13 converges "within approximately 1.5 s", all forces tend to zero and the goal is reached.""")

code("""print(f"{'estimator':24s} {'r13 [s]':>8s} {'phi13 [s]':>9s} {'forces [s]':>10s} {'max|r12|':>9s} {'final |r13|':>11s} {'final |phi12|,|phi13|':>22s} {'goal miss':>16s}")
print(f"{'thesis (text)':24s} {'~1.5':>8s} {'quick':>9s} {'-> 0':>10s} {'~0':>9s} {'-> 0':>11s} {'-> 0':>22s} {'not visible':>16s}")
table = {}
for name in ("thesis-phi (4.57)", "corrected", "ls", "corrected, bias 0.5 rad", "ls, bias 0.5 rad"):
    run = runs[name]; c = convergence(run, GOAL); table[name] = c
    print(f"{name:24s} {c.r_time[1]:8.2f} {c.phi_time[1]:9.2f} {c.force_time:10.2f} {np.linalg.norm(run.r_error[:, 0], axis=1).max():9.3f} "
          f"{c.r_final[1]:11.4f} {str(c.phi_final.round(4)):>22s} {c.goal_miss[0]:8.4f} m {c.goal_miss[1]:+.4f}")
print(f"printed (4.78): phi_tilde after 30 ms = {printed.phi_error[-1].round(3)} rad (antipode +-pi)")
assert table["ls"].r_time[1] < 1.5 and table["ls"].phi_time[1] < 1.5 and table["ls"].force_final < 1e-3
assert table["ls, bias 0.5 rad"].r_time[1] < 1.5
assert np.isinf(table["corrected"].r_time).all() and table["corrected"].force_time < 2.0
assert np.isinf(table["corrected, bias 0.5 rad"].r_time).all()
assert np.all(np.abs(printed.phi_error[-1]) > 3.0)""")

md("""## Part 2 — why the force-driven law stalls: excitation over time

(4.78) regresses the orientations on `W_u = [^2f_2, s(^2f_2), ...]`, the measured forces. Those vanish as soon
as the estimates make the commanded motion rigid for the *current* twist (a one-parameter family per arm,
not only the truth), so `W_u` stops being persistently exciting in closed loop, whatever Theorem 9 assumes.
The velocity regression of the default estimator is excited by the object motion itself (Proposition 4:
body-frame twist not collinear over time; the thesis' example has `omega_dot = 0`, so (4.28) is not needed).
Below: the PE measure (A.12), smallest eigenvalue of the Gram over a sliding 1 s window, along the runs.""")

code("""def regressors(run):
    every = max(1, int(round(0.02 / (run.t[1] - run.t[0]))))   # sample every 20 ms
    W_v, W_f = [], []
    for k in range(0, len(run.t), every):
        _, meas = sim.respond(run.object_pose[k], run.r_hat[k], run.phi_hat[k], GOAL / T_SIM)
        W_v.append(velocity_regressor(meas)[0][2:4, 4:])               # block of EE 3: (u_13, r_13)
        W_f.append(np.hstack(list(force_matrix(meas.forces[1:]))))    # W_u of (4.77)
    return run.t[::every], np.array(W_v), np.array(W_f)

fig, ax = plt.subplots(figsize=(8, 3.5))
for name, style in (("corrected", "C1"), ("ls", "C0")):
    t, W_v, W_f = regressors(runs[name])
    pv, pf = pe_measure(W_v, t, 1.0), pe_measure(W_f, t, 1.0)
    ax.semilogy(pv.t, pv.lambda_min, style, label=f"{name}: velocity regressor (EE 3)")
    ax.semilogy(pf.t, np.maximum(pf.lambda_min, 1e-16), style + "--", label=f"{name}: force regressor W_u")
    print(f"{name:10s} alpha_1 over 1 s windows: velocity {pv.alpha1:.2e}, forces: first window {pf.lambda_min[0]:.2e}, last {pf.lambda_min[-1]:.2e}")
    if name == "corrected":
        assert pf.lambda_min[-1] < 1e-3 * pf.lambda_min[0], "force excitation must fade"
    assert pv.alpha1 > 0
ax.set_xlabel("window start [s]"); ax.set_ylabel(r"$\\lambda_{min}$ of 1 s Gram"); ax.legend(fontsize=7); fig.tight_layout(); show(fig)""")

md("""### Faster rotations and N = 4

Settling times (1 cm / 0.01 rad, over 10 s) of the sign-corrected thesis law and of the default, for the thesis'
rotation (pi/2 in 10 s) times 1, 4 and 10, with N = 3 and with a fourth arm (EE 4 at (0, -0.86) m, phi = 0, biased by
(0.1, 0.06) m and -0.3 rad). `inf`: not settled.""")

code("""r4 = np.vstack([R_TRUE, [[0.0, -0.86]]]); phi4 = np.r_[PHI_TRUE, 0.0]
four = AdaptiveCooperation(r4, phi4, r4 + [[0, 0], [0, -0.14], [0.1, 0.06]], phi4 + [0, 0.3, -0.3], C, K_U, K_R)
rows = []
for label, s in (("N=3", sim), ("N=4", four)):
    for factor in (1, 4, 10):
        goal = GOAL * [1, 1, factor]
        for est in ("corrected", "ls"):
            c = convergence(s.run(goal / T_SIM, T_SIM, DT, estimator=est), goal)
            rows.append((label, factor, est, c.r_time.max(), c.phi_time.max(), c.r_final.max()))
            print(f"{label} rotation x{factor:2d} {est:9s}: r settled {c.r_time.max():5.2f} s, phi settled {c.phi_time.max():5.2f} s, "
                  f"forces < 0.1 N after {c.force_time:5.2f} s, final max|r_tilde| {c.r_final.max():.4f} m, |phi_tilde| {c.phi_final.max():.4f} rad")
assert all(r[3] < 1.5 for r in rows if r[2] == "ls"), "default settles within 1.5 s in every case\"""")

md("""## Part 3 — SE(3): effect of biased grasps (4.8)-(4.13), and excitation

Dual-Panda beam scenario (thesis 3.4.1). Arm 2's grasp estimate is biased by a rotation about the beam axis and a
displacement along it. The desired object wrench (hold the beam against gravity) allocated with the estimates (4.13)
produces, under the true grasp, the object wrench `(I + U) h_o^d` (4.8)/(4.11) and an internal (squeezing)
component; the internal wrenches computed from estimates (4.12) leak into the external space.""")

code("""import pinocchio as pin
from coop_pin import load_scenario
from coop_pin.grasp_uncertainty import external_wrench_leak, grasp_error_matrix, internal_wrench_leak
from coop_pin.excitation import displacement_regressor, orientation_regressor, proposition2_margin

system = load_scenario("../robots/dual_panda_beam.toml")
wMo = system.object_pose0
r = np.array([g.translation for g in system.grasps])            # ^o r_i
oR = np.array([g.rotation for g in system.grasps])              # ^o R_i
h_d = np.concatenate([-system.object.mass * np.asarray(system.gravity) @ wMo.rotation, np.zeros(3)])  # object axes
rng = np.random.default_rng(0)
L = rng.normal(size=(12, 12)); M = L @ L.T + 12 * np.eye(12); xdd = rng.normal(size=12); w = np.array([0.0, 0.3, 0.5])
print("bias (rad, m) | |U|_2 | net-wrench error |G h - h_d| | squeezing from (4.13) | leak of (4.12) into external")
for ang, d in ((0.0, 0.0), (0.05, 0.0), (0.2, 0.0), (0.0, 0.05), (0.2, 0.05)):
    oR_hat = oR.copy(); oR_hat[1] = oR[1] @ pin.exp3(np.array([0.0, ang, 0.0]))
    r_hat = r.copy(); r_hat[1] = r[1] + [0.0, d, 0.0]
    U = grasp_error_matrix(r, oR, r_hat, oR_hat)
    ext = external_wrench_leak(r, oR, r_hat, oR_hat, h_d)
    leak = internal_wrench_leak(M, r, oR, r_hat, oR_hat, w, xdd)
    print(f"{ang:4.2f} {d:4.2f}        | {np.linalg.norm(U, 2):.3f} | {np.linalg.norm(ext.object_wrench - h_d):8.3f} N | "
          f"{np.linalg.norm(ext.internal):8.3f} | {np.linalg.norm(leak.object_wrench):8.3f}")
    if ang == d == 0.0:
        assert np.linalg.norm(U) < 1e-9 and np.linalg.norm(ext.internal) < 1e-9 and np.linalg.norm(leak.object_wrench) < 1e-9""")

code("""t = np.linspace(0, 4 * np.pi, 2001)
coning = np.stack([0.7 * np.cos(t), 0.7 * np.sin(t), 0.4 + 0 * t], -1)
coning_dot = np.stack([-0.7 * np.sin(t), 0.7 * np.cos(t), 0 * t], -1)
axis = np.array([0.0, 0.6, 0.8]); fixed = (1 + 0.5 * np.sin(t))[:, None] * axis; fixed_dot = (0.5 * np.cos(t))[:, None] * axis
fig, ax = plt.subplots(figsize=(8, 3.5))
for name, (w_, wd_) in {"coning (PE)": (coning, coning_dot), "fixed axis (not PE)": (fixed, fixed_dot)}.items():
    for reg, style, lab in ((orientation_regressor(w_), "-", "orientation S(w) (4.19)"), (displacement_regressor(w_, wd_), "--", "displacement (4.25)")):
        m = pe_measure(reg, t, 1.0)
        ax.semilogy(m.t, np.maximum(m.lambda_min, 1e-18), style, label=f"{name}: {lab}")
        print(f"{name:20s} {lab:26s} alpha_1 = {m.alpha1:.3e}, |w x w_dot| min = {proposition2_margin(w_, wd_).min():.2e}")
        assert (m.alpha1 > 1e-3) == name.startswith("coning")
ax.set_xlabel("window start [s]"); ax.set_ylabel(r"$\\lambda_{min}$ of 1 s Gram"); ax.legend(fontsize=7); fig.tight_layout(); show(fig)""")


md("""## Part 4 — beyond the thesis: SE(3) cascaded estimation on the real arms

Both scenarios are simulated with the closed-chain dynamics (`coop_pin.simulate`, Gauss' principle, RK4) while the arms track
an object rotation (inertia-weighted joint PD + gravity + weight share, `coop_pin.excitation_runs`). Each arm only knows its
own EE twist in its EE frame. The cascade: relative orientation from the angular velocities (4.14) by Wahba's problem (SVD),
then the displacement from the velocity form of (4.22) with that rotation. A PE monitor (A.12) on `S(^1 omega)` (1 s windows)
withholds the estimate when the motion keeps one rotation axis. Measurements get white noise (1 mrad/s, 1 mm/s).""")

code("""from coop_pin.excitation_runs import drive_rotation
from coop_pin.cascaded_estimation import cascaded_estimate, ee_local_twists
A_ROT = 0.15
MOTIONS = {"PE (two axes)": lambda t: [A_ROT * np.sin(np.pi * t), A_ROT * np.sin(1.7 * np.pi * t), 0.0],
           "fixed axis (not PE)": lambda t: [0.0, 0.0, A_ROT * np.sin(np.pi * t)]}
noise = np.random.default_rng(1)
se3 = {}
for scen in ("dual_panda_beam", "tri_hetero_plate"):
    system_s = load_scenario(f"../robots/{scen}.toml")
    for name, rot in MOTIONS.items():
        traj = drive_rotation(system_s, rot, 1.2, 4e-3)
        tw = np.array([ee_local_twists(system_s, list(q), list(v)) for q, v in zip(traj.q, traj.v)])
        tw_noisy = tw + 1e-3 * noise.normal(size=tw.shape)
        est = cascaded_estimate(traj.t, tw_noisy, 1.0)
        forced = cascaded_estimate(traj.t, tw_noisy, 1.0, min_excitation=-np.inf)   # what an unguarded estimator returns
        errs = []
        for j in range(1, system_s.N):
            true = system_s.grasps[0].inverse() * system_s.grasps[j]
            errs.append((np.linalg.norm(pin.log3(forced.R[j - 1].T @ true.rotation)), np.linalg.norm(forced.r[j - 1] - true.translation)))
        errs = np.array(errs)
        se3[scen, name] = (system_s, traj, tw, est, forced)
        print(f"{scen:17s} {name:20s} residual {traj.residual.max():.1e}  alpha_1/alpha_2 {est.alpha1 / max(est.alpha2, 1):.2e}  "
              f"excited={est.excited}  unguarded errors: rot {errs[:, 0].max():.2e} rad, r {errs[:, 1].max():.2e} m")
        assert est.excited == name.startswith("PE"), est.message
        if est.excited:
            assert errs[:, 0].max() < 0.01 and errs[:, 1].max() < 0.01""")

code("""fig, ax = plt.subplots(figsize=(8, 3.5))
for (scen, name), (system_s, traj, tw, est, forced) in se3.items():
    m = pe_measure(orientation_regressor(tw[:, 0, 3:]), traj.t, 0.5)
    ax.semilogy(m.t, np.maximum(m.lambda_min, 1e-12), label=f"{scen}: {name}")
ax.set_xlabel("window start [s]"); ax.set_ylabel(r"$\\lambda_{min}$ of 0.5 s Gram of $S(\\omega)$"); ax.legend(fontsize=7); fig.tight_layout(); show(fig)""")

code("""# convergence with the amount of data: estimate from [0, t] (noisy beam run), with the monitor's verdict
system_s, traj, tw, est, _ = se3["dual_panda_beam", "PE (two axes)"]
tw_noisy = tw + 1e-3 * np.random.default_rng(2).normal(size=tw.shape)
true = system_s.grasps[0].inverse() * system_s.grasps[1]
ends, rot_err, pos_err = np.arange(0.2, 1.21, 0.1), [], []
for t_end in ends:
    k = int(round(t_end / (traj.t[1] - traj.t[0]))) + 1
    e = cascaded_estimate(traj.t[:k], tw_noisy[:k], min(1.0, traj.t[k - 1]))
    rot_err.append(np.linalg.norm(pin.log3(e.R[0].T @ true.rotation)) if e.excited else np.nan)
    pos_err.append(np.linalg.norm(e.r[0] - true.translation) if e.excited else np.nan)
    print(f"data up to {t_end:.1f} s: excited={e.excited}, rotation error {rot_err[-1]:.2e} rad, displacement error {pos_err[-1]:.2e} m")
fig, ax = plt.subplots(figsize=(7, 3))
ax.semilogy(ends, rot_err, "o-", label="rotation error [rad]"); ax.semilogy(ends, pos_err, "s-", label="displacement error [m]")
ax.set_xlabel("data used up to t [s]"); ax.legend(); ax.set_title("dual-Panda beam, PE motion, noisy measurements"); fig.tight_layout(); show(fig)
assert np.nanmax(rot_err[-3:]) < 0.01 and np.nanmax(pos_err[-3:]) < 0.01""")

md("""With the cascaded estimate, the biased coordination's internal wrench vanishes: allocating the beam's weight (4.13) with a
biased grasp of arm 2 (0.1 rad, 3 cm) squeezes the beam; with the estimated grasp (arm 1's grasp known, arm 2's from the
estimate `oMee_2 = oMee_1 1M2`) the squeeze is at the level of the measurement noise.""")

code("""system_s, traj, tw, est, _ = se3["dual_panda_beam", "PE (two axes)"]
r = np.array([g.translation for g in system_s.grasps]); oR = np.array([g.rotation for g in system_s.grasps])
wMo = system_s.object_pose0
h_d = np.concatenate([-system_s.object.mass * np.asarray(system_s.gravity) @ wMo.rotation, np.zeros(3)])
oR_b, r_b = oR.copy(), r.copy()
oR_b[1] = oR[1] @ pin.exp3(np.array([0.1, 0.0, 0.0])); r_b[1] = r[1] + [0.03, 0.0, 0.0]
oM2_hat = system_s.grasps[0] * pin.SE3(est.R[0], est.r[0])
oR_e, r_e = oR.copy(), r.copy(); oR_e[1], r_e[1] = oM2_hat.rotation, oM2_hat.translation
squeeze_biased = np.linalg.norm(external_wrench_leak(r, oR, r_b, oR_b, h_d).internal)
squeeze_est = np.linalg.norm(external_wrench_leak(r, oR, r_e, oR_e, h_d).internal)
print(f"internal wrench from allocating the weight: biased grasp {squeeze_biased:.3f}, estimated grasp {squeeze_est:.2e} (N, N m)")
assert squeeze_est < 0.01 * squeeze_biased""")

nb.cells = cells
nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
nbf.write(nb, Path(__file__).with_name("06_grasp_estimation.ipynb"))
