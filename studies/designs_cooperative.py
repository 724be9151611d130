"""Study (not a timing): the dual-Panda beam with an unknown 2 kg on each arm, issue 16 (docs/lemma3.md).

    PYTHONPATH=src python studies/designs_cooperative.py [--out FILE]

The beam of section 3.4.1 (`robots/dual_panda_beam.toml`); true arms: links 10 % (seeds 10, 11)
and 2 kg at 5 cm beyond each EE frame; every controller uses the nominal models. Simulated: the
compliance hold of `coop_pin.experiments.theorem7_hold` (the law the existing Theorem 7 check
uses; it has no Lambda_hat, so the disturbance is ``h_tilde_i = J_bar_i^T (Gamma_hat_i - Gamma_i)``).
Theorem 7's bound through the peak-to-peak gains of (3.83) is evaluated for that h_tilde and
for the per-arm h_tilde of the torque-level design, ``||h_tilde_i|| <= ||J_bar_i^T|| (rho'_i +
||d_i||)`` (3.81) with ``Lambda eta = -(tau_r + d)``, once with the stated gain (T1) and once with
the exact requirement at the pose (``r = ||K|| e_max``, at rest). The torque-level design itself
is simulated in the closed chain by `designs_cooperative_sim.py`.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # must precede the numpy import

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from coop_pin.analysis import net_disturbance_bound  # noqa: E402
from coop_pin.dynamics.system import load_scenario  # noqa: E402
from coop_pin.experiments.theorem7_bound import peak_gains  # noqa: E402
from coop_pin.experiments.theorem7_hold import (  # noqa: E402
    ComplianceHold,
    disturbance_bounds,
    hold_linearization,
    static_disturbance,
    with_arms,
)
from coop_pin.model.files import atomic_write  # noqa: E402
from coop_pin.model.impedance_params import ImpedanceParams  # noqa: E402
from coop_pin.robust import nominal_estimate, perturbed  # noqa: E402
from coop_pin.robust.gains import (  # noqa: E402
    exact_gain,  # noqa: E402
    gain_norm,
    torque_gain,
)
from coop_pin.robust.sweep import UncertainSet, sweep_bounds  # noqa: E402
from coop_pin.robust.uncertain_models import batch_inertia, batch_nonlinear  # noqa: E402
from coop_pin.sim.simulator import simulate  # noqa: E402

SCENARIO = Path(__file__).parents[1] / "robots" / "dual_panda_beam.toml"
PAYLOAD, COM, LINK, E_MAX = 2.0, (0.0, 0.0, 0.05), 0.1, 0.1
KP, KD = 100.0, 20.0


def per_arm_torque_bounds(true, est_arm, q, i: int, samples: int) -> dict:
    """(T1) over the arm's set (links 10 %, payload 0-2 kg, at rest) and the exact requirement at q."""
    r = gain_norm(KP * np.eye(7), KD * np.eye(7)) * E_MAX
    b = sweep_bounds(UncertainSet(est_arm, (0.0, PAYLOAD), COM, LINK, seed=10 + i, velocity_fraction=0.0),
                     nominal_estimate(est_arm), samples, n_starts=1)
    t1 = torque_gain(b.cond.refined, b.inertia_error.refined, r, b.phi.refined)
    d_max = b.inertia_error.refined * r + b.phi.refined
    z = np.zeros((1, 7))
    L, Lh = batch_inertia(true, q[None]), batch_inertia(est_arm, q[None])
    dG = batch_nonlinear(est_arm, q[None], z) - batch_nonlinear(true, q[None], z)
    ex = float(exact_gain(L, Lh, dG, r)[0])
    d_pose = float(np.linalg.norm(Lh[0] - L[0], 2) * r + np.linalg.norm(dG[0]))
    return {"r": r, "T1_Nm": t1, "d_max_Nm": d_max, "exact_at_pose_Nm": ex, "d_at_pose_Nm": d_pose,
            "tau_tilde_T1_Nm": t1 + d_max, "tau_tilde_exact_Nm": ex + d_pose}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=4096, help="sweep samples per arm for (T1)")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON (atomically)")
    args = ap.parse_args(argv)
    nominal = load_scenario(SCENARIO)
    true_arms = [perturbed(a, PAYLOAD, COM, LINK, LINK, seed=10 + i) for i, a in enumerate(nominal.arms)]
    true = with_arms(nominal, true_arms)
    ctrl = ComplianceHold.at_rest(nominal, nominal.arms, ImpedanceParams())
    traj = simulate(true, true.q0, [np.zeros(7)] * 2, ctrl, duration=2.5, dt=5e-3)
    wMo0 = nominal.object_pose0
    dp = np.linalg.norm(traj.object_pose[:, :3] - wMo0.translation, axis=1)
    dth = np.array([np.linalg.norm(pin.log3(pin.XYZQUATToSE3(x).rotation @ wMo0.rotation.T))
                    for x in traj.object_pose])
    gains = peak_gains(hold_linearization(true, ImpedanceParams()))
    r = nominal.grasp_vectors(wMo0)
    h = static_disturbance(true_arms, nominal.arms, nominal.q0)
    arms = [per_arm_torque_bounds(t, e, q, i, args.samples)
            for i, (t, e, q) in enumerate(zip(true_arms, nominal.arms, nominal.q0))]
    bounds = {}
    zero = np.zeros(7)
    cases = {"hold, torque error at the pose +10%": [1.1 * np.linalg.norm(e.nonlinear_effects(q, zero) -
                                                                         t.nonlinear_effects(q, zero))
                                                     for t, e, q in zip(true_arms, nominal.arms, nominal.q0)],
             "torque-level design, (T1) gain": [a["tau_tilde_T1_Nm"] for a in arms],
             "torque-level design, exact requirement at the pose": [a["tau_tilde_exact_Nm"] for a in arms]}
    for label, taus in cases.items():
        fb = [disturbance_bounds(a, q, p) for a, q, p in zip(true_arms, nominal.q0, taus)]
        F, T = net_disturbance_bound(r, [f for f, _ in fb], [t for _, t in fb])
        bp, br = gains.bound(F, T)
        bounds[label] = {"tau_tilde_Nm": taus, "F_N": F, "T_Nm": T, "position_m": bp, "rotation_rad": br}
        print(f"{label:52s} ||tau_tilde_i|| {np.round(taus, 3)} N m -> ||dp|| <= {bp * 1e3:9.3f} mm, "
              f"||dtheta|| <= {br * 1e3:9.3f} mrad", flush=True)
    print(f"simulated hold: max ||dp|| {dp.max() * 1e3:.3f} mm, max ||dtheta|| {dth.max() * 1e3:.3f} mrad")
    out = {"machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}",
           "payload_kg": PAYLOAD, "link_error": LINK, "h_tilde_at_rest": h.tolist(),
           "simulated_hold": {"max_dp_m": float(dp.max()), "max_dtheta_rad": float(dth.max()),
                              "final_dp_m": float(dp[-1]), "final_dtheta_rad": float(dth[-1])},
           "per_arm": arms, "theorem7_bounds": bounds}
    if args.out:
        atomic_write(args.out, lambda f: f.write(json.dumps(out, indent=1).encode()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
