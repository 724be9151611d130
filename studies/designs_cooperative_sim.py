"""Study (not a timing): the robust terms simulated inside the dual-Panda beam, issue 16 (docs/lemma3.md).

    PYTHONPATH=src python studies/designs_cooperative_sim.py [--duration 2.5] [--out FILE]

The beam of section 3.4.1 (`robots/dual_panda_beam.toml`), true arms as in
`designs_cooperative.py` (links 10 %, seeds 10, 11, an unknown 2 kg 5 cm beyond each EE frame),
nominal models in every controller, the Simulator (RK4, 1 ms, torques held over each step) as
plant. Controllers: (a) the compliance hold of `coop_pin.experiments.theorem7_hold`; (b) the
same hold plus each arm's torque-level robust term about its rest configuration
(`coop_pin.experiments.theorem7_robust.RobustHold`, K_P = 100 I, K_D = 20 I, P = diag(K_P, I))
with the exact requirement at the pose and with the stated gain (T1) over the arm's set
(links 10 %, payload 0-2 kg, at rest, 4096 samples; r = ||K|| e_max, e_max = 0.1); (c) the
weighted design with its gain. Boundary layers: the study's epsilon = 0.05 and the width a 1 ms
hold allows, ``2 dt Q_22 B_M T`` for a robust torque of norm T. Reported per run: the object pose
error over time, Theorem 7's bound a priori (per-arm ``||tau_tilde_i|| = 1.1 ||Gamma_hat_i -
Gamma_i|| + T_i`` at the pose) and a posteriori (the sup of the measured ``h_tilde_i``), Theorem 7
with the in-layer term credited as stiffness and damping (docs/lemma3.md section 7: the sup of the
measured net ``sum G_i h_tilde'_i``, per axis with that net split by a low pass, and the least
rotation bound that per-arm force suprema allow a priori), peak |tau| / limit, chattering (mean ||tau_k+1 - tau_k||, N m)
and the time inside the layer.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # must precede the numpy import

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.linalg import block_diag  # noqa: E402

from coop_pin.analysis import LowPass, axis_gains, split_bound  # noqa: E402
from coop_pin.dynamics.system import load_scenario  # noqa: E402
from coop_pin.experiments.theorem7_bound import HORIZON_DECAYS, peak_gains  # noqa: E402
from coop_pin.experiments.theorem7_hold import ComplianceHold, disturbance_bounds, hold_linearization, with_arms  # noqa: E402
from coop_pin.experiments.theorem7_robust import (  # noqa: E402
    RobustHold,
    credited_disturbance,
    credited_linearization,
    credited_terms,
    rotation_floor,
    run_hold,
    split_corners,
    theorem7_pose_bound,
)
from coop_pin.model.errors import CoopPinError  # noqa: E402
from coop_pin.model.files import atomic_write  # noqa: E402
from coop_pin.model.grasp import grasp_blocks  # noqa: E402
from coop_pin.model.impedance_params import ImpedanceParams  # noqa: E402
from coop_pin.robust import nominal_estimate, perturbed  # noqa: E402
from coop_pin.robust.controllers import RobustTracker  # noqa: E402
from coop_pin.robust.gains import (  # noqa: E402
    exact_gain,  # noqa: E402
    gain_norm,
    torque_gain,
    weighted_gain,
)
from coop_pin.robust.sweep import UncertainSet, sweep_bounds  # noqa: E402
from coop_pin.robust.uncertain_models import batch_inertia, batch_nonlinear  # noqa: E402

SCENARIO = Path(__file__).parents[1] / "robots" / "dual_panda_beam.toml"
PAYLOAD, COM, LINK, E_MAX, DT = 2.0, (0.0, 0.0, 0.05), 0.1, 0.1, 1e-3
KP, KD = 100.0 * np.eye(7), 20.0 * np.eye(7)
P = block_diag(KP, np.eye(7))


def arm_gains(true, est_arm, q, i: int, samples: int) -> dict:
    """Torque-level gains (T1 over the set, exact at q) and the weighted design's, N m; B_M, ||dGamma||."""
    r = gain_norm(KP, KD) * E_MAX
    b = sweep_bounds(UncertainSet(est_arm, (0.0, PAYLOAD), COM, LINK, seed=10 + i, velocity_fraction=0.0),
                     nominal_estimate(est_arm), samples, n_starts=1)
    L, Lh, z = batch_inertia(true, q[None]), batch_inertia(est_arm, q[None]), np.zeros((1, 7))
    dG = batch_nonlinear(est_arm, q[None], z) - batch_nonlinear(true, q[None], z)
    aL = b.alpha_radius.refined
    rho_w = weighted_gain(aL, b.estimate_norm.refined, r, b.inv_phi_weighted.refined) if aL < 1.0 else None
    return {"r": r, "B_M": b.B_M.refined, "alpha_L": aL, "T1_Nm": torque_gain(b.cond.refined, b.inertia_error.refined,
                                                                                 r, b.phi.refined),
            "exact_at_pose_Nm": float(exact_gain(L, Lh, dG, r)[0]), "weighted_rho": rho_w,
            "weighted_torque_Nm": None if rho_w is None else float(np.sqrt(b.estimate_norm.refined) * rho_w),
            "dGamma_at_pose_Nm": float(np.linalg.norm(dG[0]))}


def controllers(nominal, gains) -> dict:
    """Label -> (controller, per-arm bound of ||tau_r||, N m)."""
    hold = ComplianceHold.at_rest(nominal, nominal.arms, ImpedanceParams())
    q22 = RobustTracker(nominal_estimate(nominal.arms[0]), KP, KD, 0.0, P=P).Q[7, 7]
    out = {"hold": (hold, [0.0, 0.0])}
    for label, design, rho_key, t_key in (("torque-level, exact gain", "torque", "exact_at_pose_Nm", "exact_at_pose_Nm"),
                                          ("torque-level, gain (T1)", "torque", "T1_Nm", "T1_Nm"),
                                          ("weighted", "weighted", "weighted_rho", "weighted_torque_Nm")):
        if any(g[rho_key] is None for g in gains):
            continue
        T = [g[t_key] for g in gains]
        widths = {"0.05": [0.05, 0.05], "hold width": [2 * DT * q22 * g["B_M"] * t for g, t in zip(gains, T)]}
        for name, eps in widths.items():
            trackers = [RobustTracker(nominal_estimate(a), KP, KD, g[rho_key], P=P, epsilon=e, design=design)
                        for a, g, e in zip(nominal.arms, gains, eps)]
            out[f"{label}, epsilon {name} ({', '.join(f'{e:.3g}' for e in eps)})"] = (RobustHold.at_rest(hold, trackers), T)
    return out


def credited_bound(run, ctrl, true, r) -> dict:
    """Theorem 7 with the in-layer robust term as stiffness and damping (docs/lemma3.md section 7):
    the peak gains of the credited (3.83) times the sup of the measured net ``sum G_i h_tilde'_i``, in
    norms, per axis (``axis_*``: the per-axis gains times the sup of each component) and per axis with
    the net split by the low passes of ``split_corners(DT)`` (``split_*``; the corner each term took, 0:
    none; the bounds in wrench and in static-displacement coordinates per axis; the sup of each component
    of the low-passed net per corner; ``int |H_zz|`` against ``(K'^-1)_zz``, equal for the sag axis's
    impulse response, which does not change sign: the integration's error), and the least rotation bound that
    per-arm force suprema as large as the measured ``||f_tilde'_i||`` allow a priori."""
    n = true.N
    K_x, D_x = credited_terms(true, ctrl) if isinstance(ctrl, RobustHold) else (np.zeros((n, 6, 6)),) * 2
    dyn = credited_linearization(hold_linearization(true, ImpedanceParams()), r, K_x, D_x)
    per_arm = credited_disturbance(run, r, K_x, D_x)                                   # h_tilde'_i, (T, N, 6)
    net = np.einsum("nij,tnj->ti", grasp_blocks(r), per_arm)
    F, T = (float(np.linalg.norm(net[:, s], axis=1).max()) for s in (slice(0, 3), slice(3, 6)))
    p, a = peak_gains(dyn).bound(F, T)
    w = np.abs(net).max(axis=0)
    gains = axis_gains(dyn, HORIZON_DECAYS)
    ap, aa = gains.bound(w)
    split = split_bound(dyn, net, DT, split_corners(DT), HORIZON_DECAYS)
    return {"position_m": p, "rotation_rad": a, "sup_net_force_N": F, "sup_net_torque_Nm": T,
            "axis_position_m": ap, "axis_rotation_rad": aa, "sup_net_abs": w.tolist(),
            "split_position_m": split.position, "split_rotation_rad": split.rotation,
            "split_axes": split.axes.tolist(), "split_corners_rad_s": split.corner.tolist(),
            "split_wrench_axes": split.wrench.tolist(), "split_static_axes": split.static.tolist(),
            "sag_gain_integration_error": float(gains.g[2, 2] / np.linalg.inv(dyn.K)[2, 2] - 1.0),
            "prior_rotation_floor_rad": rotation_floor(dyn, r, np.linalg.norm(per_arm[:, :, :3], axis=2).max(axis=0)),
            "split_sup_low_passed": {f"{c:.0f}": np.abs(LowPass(float(c)).filter(net, DT)).max(axis=0).tolist()
                                     for c in split_corners(DT)},
            "stiffness_added_N_per_m": [float(np.linalg.eigvalsh(0.5 * (k[:3, :3] + k[:3, :3].T))[0]) for k in K_x]}


def run_metrics(run, nominal, true, gains, pg, T, ctrl) -> dict:
    """Pose error over time, Theorem 7 a priori, a posteriori and credited, torques, chattering, layer time."""
    r = nominal.grasp_vectors(nominal.object_pose0)
    fb = [disturbance_bounds(a, q, 1.1 * g["dGamma_at_pose_Nm"] + t)
          for a, q, g, t in zip(true.arms, nominal.q0, gains, T)]
    prior = theorem7_pose_bound(pg, r, [f for f, _ in fb], [t for _, t in fb])
    post = theorem7_pose_bound(pg, r, run.h_force.max(axis=0), run.h_torque.max(axis=0))
    every = max(1, int(round(0.05 / DT)))
    limits = np.array([a.effort_limit for a in nominal.arms])
    return {"t_s": run.t[::every].tolist(), "dp_m": run.dp[::every].tolist(), "dtheta_rad": run.dtheta[::every].tolist(),
            "max_dp_m": float(run.dp.max()), "final_dp_m": float(run.dp[-1]), "max_dtheta_rad": float(run.dtheta.max()),
            "robust_torque_bound_Nm": T,
            "theorem7_prior": {"position_m": prior[0], "rotation_rad": prior[1]},
            "theorem7_measured_h": {"position_m": post[0], "rotation_rad": post[1],
                                    "sup_force_N": run.h_force.max(axis=0).tolist(),
                                    "sup_torque_Nm": run.h_torque.max(axis=0).tolist()},
            "theorem7_credited": credited_bound(run, ctrl, true, r),
            "peak_tau_over_limit": run.peak_over_limit(limits), "max_robust_torque_Nm":
                float(np.linalg.norm(run.tau_r, axis=2).max()), "chatter_Nm_per_step": run.chattering(),
            "in_layer_fraction": float(run.in_layer.mean())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=2.5)
    ap.add_argument("--samples", type=int, default=4096, help="sweep samples per arm for (T1) and the weighted gain")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON (atomically)")
    args = ap.parse_args(argv)
    nominal = load_scenario(SCENARIO)
    true = with_arms(nominal, [perturbed(a, PAYLOAD, COM, LINK, LINK, seed=10 + i) for i, a in enumerate(nominal.arms)])
    gains = [arm_gains(t, e, q, i, args.samples) for i, (t, e, q) in enumerate(zip(true.arms, nominal.arms, nominal.q0))]
    print("per-arm gains:", json.dumps(gains), flush=True)
    pg = peak_gains(hold_linearization(true, ImpedanceParams()))
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}",
           "payload_kg": PAYLOAD, "link_error": LINK, "dt_s": DT, "duration_s": args.duration, "per_arm": gains, "runs": {}}
    for label, (ctrl, T) in controllers(nominal, gains).items():
        try:
            with np.errstate(all="ignore"):
                run = run_hold(true, ctrl, args.duration, DT)
            m = run_metrics(run, nominal, true, gains, pg, T, ctrl)
        except (CoopPinError, np.linalg.LinAlgError) as exc:  # a chattering run can leave the manifold
            m = {"failed": f"{type(exc).__name__}: {exc}"}
        out["runs"][label] = m
        print(f"{label:60s} " + "  ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                          for k, v in m.items() if not isinstance(v, list)), flush=True)
    if args.out:
        atomic_write(args.out, lambda f: f.write(json.dumps(out, indent=1).encode()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
