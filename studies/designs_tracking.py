"""Study (not a timing): one true Panda tracking with each robust design, issue 16 (docs/lemma3.md).

    PYTHONPATH=src python studies/designs_tracking.py [--duration 1.0] [--out FILE]

True arm: Panda, links 10 % (seed 0) and an unknown 2 kg payload 5 cm beyond the EE frame;
every controller uses the nominal model. Trajectory, gains and sampling: ``q_d = q0 + 0.2 sin(w t)``, w = 1..2 rad/s, K_P = 100 I,
K_D = 20 I, P = diag(K_P, I), RK4 with a zero-order hold at 0.5 ms, start 0.01 rad off. Gains
come from a 4096-sample sweep of links 10 %, payload 0-3 kg, state-dependent through
``r = Q_M + ||K|| ||e||``. Boundary layers: the study's epsilon = 0.05 and the width a 0.5 ms
hold needs, ``2 dt Q_22 B_M T`` for a robust torque of norm T. Reported: the ultimate error
(max ||e|| over t >= 0.5 s) against the predicted bound, peak |tau_i| / limit_i, chattering
(mean ||tau_k+1 - tau_k|| per step, N m) and the time spent outside the layer.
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

from coop_pin.model.arm import Arm  # noqa: E402
from coop_pin.model.files import atomic_write  # noqa: E402
from coop_pin.robust import nominal_estimate, perturbed  # noqa: E402
from coop_pin.robust.controllers import RobustTracker  # noqa: E402
from coop_pin.robust.gains import gain_norm, torque_gain, weighted_gain  # noqa: E402
from coop_pin.robust.sweep import UncertainSet, sweep_bounds  # noqa: E402
from coop_pin.robust.tracking_simulation import SineTrajectory, simulate_tracking  # noqa: E402
from coop_pin.robust.uncertain_models import FrozenEstimate  # noqa: E402

KP, KD, DT, E0 = 100.0 * np.eye(7), 20.0 * np.eye(7), 5e-4, 0.01
Q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 2.0, 0.8])


def metrics(run, c, limits, predicted) -> dict:
    after = run.t >= 0.5 * run.t[-1]
    finite = bool(np.all(np.isfinite(run.e_norm)))
    return {"finite": finite, "ultimate": float(run.e_norm[after].max()) if finite else None,
            "predicted": predicted, "peak_tau_over_limit": float(np.nanmax(np.abs(run.tau) / limits)) if finite else None,
            "chatter_Nm_per_step": float(np.linalg.norm(np.diff(run.tau, axis=0), axis=1).mean()) if finite else None,
            "outside_layer_fraction": float(np.mean(~run.in_layer)),
            "max_vdot_plus_ePe_outside": float((run.v_dot + run.e_P)[~run.in_layer].max())
            if finite and np.any(~run.in_layer) else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument("--samples", type=int, default=4096, help="sweep samples for the gains")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON (atomically)")
    args = ap.parse_args(argv)
    arm = Arm.from_robot("panda")
    est = nominal_estimate(arm)
    b = sweep_bounds(UncertainSet(arm, (0.0, 3.0), (0, 0, 0.05), 0.1, seed=0), est, args.samples)
    true = perturbed(arm, 2.0, (0, 0, 0.05), 0.1, 0.1, seed=0)
    traj = SineTrajectory(Q0, np.full(7, 0.2), np.linspace(1.0, 2.0, 7))
    K, P, limits = gain_norm(KP, KD), block_diag(KP, np.eye(7)), arm.effort_limit
    e_max = 2 * np.sqrt(7) * E0

    def r(e):
        return traj.acceleration_bound + K * e

    def rho_w(e):
        return weighted_gain(b.alpha_radius.refined, b.estimate_norm.refined, r(e), b.inv_phi_weighted.refined)

    def rho_t(e):
        return torque_gain(b.cond.refined, b.inertia_error.refined, r(e), b.phi.refined)

    q22 = RobustTracker(est, KP, KD, 0.0, P=P).Q[7, 7]
    T_w, T_t = np.sqrt(b.estimate_norm.refined) * rho_w(e_max), rho_t(e_max)
    runs = {"computed torque (nominal)": (RobustTracker(est, KP, KD, 0.0, P=P), None),
            "PD + gravity (nominal)": (RobustTracker(FrozenEstimate(arm, Q0), KP, KD, 0.0, P=P), None)}
    for label, design, rho, T in (("weighted", "weighted", rho_w, T_w), ("torque", "torque", rho_t, T_t)):
        for eps in (0.05, 2 * DT * q22 * b.B_M.refined * T):
            runs[f"{label}, epsilon {eps:.3g}"] = (RobustTracker(est, KP, KD, rho, P=P, epsilon=eps, design=design),
                                                    (rho, eps))
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}",
           "sweep_samples": args.samples, "dt": DT, "duration": args.duration, "torque_limits": limits.tolist(),
           "gains_at_e_max": {"e_max": e_max, "weighted_torque_Nm": T_w, "torque_Nm": T_t}, "runs": {}}
    for label, (c, layer) in runs.items():
        with np.errstate(all="ignore"):
            run = simulate_tracking(true, c, traj, args.duration, DT, q0=traj(0.0)[0] + E0)
        pred = None
        if layer is not None and c.design == "torque":
            pred = c.ultimate_bound(T_t, b.B_M.refined, b.inertia_error.refined * r(e_max) + b.phi.refined)
        elif layer is not None:
            pred = c.ultimate_bound(rho_w(e_max))
        out["runs"][label] = m = metrics(run, c, limits, pred)
        print(f"{label:34s} " + "  ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in m.items()),
              flush=True)
    if args.out:
        atomic_write(args.out, lambda f: f.write(json.dumps(out, indent=1).encode()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
