"""Study (not a timing): the gain each robust design needs on the real arms, issue 16 (docs/lemma3.md).

    PYTHONPATH=src python studies/designs_study.py [--samples 131072] [--exact 2048] [--out FILE]

Panda, xArm7, Baxter (left) and TIAGo (left); links 10 % (seed 0), payload 0-3 kg at 5 cm
beyond the EE frame; estimates: the nominal model, nominal + 1.5 kg (mid-range), and, for
what an identified payload buys, the nominal model + the true 3 kg against a set whose payload
is exactly 3 kg (links still 10 %). K_P = 100 I, K_D = 20 I, Q_M = 1.358 rad/s^2, e_max = 0.1
(the README's Lemma 3 numbers), so ``r = Q_M + ||K|| e_max``. For every row: the refined
suprema, the three designs' gains, the exact torque-level requirement on fresh states, and
Lemma 3's proof step at the state where sym(Lambda^-1 Lambda_hat) is most indefinite.
The JSON is written atomically after every row; a rerun with the same ``--out`` and settings
resumes: it keeps the rows already there and computes the others.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # must precede the numpy import

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from coop_pin.model.arm import Arm  # noqa: E402
from coop_pin.model.files import atomic_write  # noqa: E402
from coop_pin.robust import nominal_estimate, payload_estimate  # noqa: E402
from coop_pin.robust.studies import (
    design_study,  # noqa: E402
    proof_step,  # noqa: E402
)
from coop_pin.robust.sweep import UncertainSet  # noqa: E402

ARMS = ("panda", "xarm7", "baxter_left", "tiago_left")
COM, LINK, Q_M, E_MAX = (0.0, 0.0, 0.05), 0.1, 1.358, 0.1
KP, KD = 100.0, 20.0


def cases(arm: Arm):
    """(label, uncertainty set, estimate) rows for one arm."""
    full = UncertainSet(arm, (0.0, 3.0), COM, LINK, seed=0)
    known = UncertainSet(arm, (3.0, 3.0), COM, LINK, seed=0)
    return [("payload 0-3 kg, nominal", full, nominal_estimate(arm)),
            ("payload 0-3 kg, nominal + 1.5 kg", full, payload_estimate(arm, (0.0, 3.0), COM)),
            ("payload 3 kg identified", known, payload_estimate(arm, (3.0, 3.0), COM))]


def demo(uset: UncertainSet, est, b, r: float) -> dict:
    """Lemma 3's proof step at the refined state of max sym_deficit."""
    s = b.sym_deficit
    q, v, m = s.q[None], s.v[None], np.array([s.payload])
    L, G = uset.true_model(q, v, m)
    step = proof_step(L[0], est.inertia(q)[0], est.nonlinear(q, v)[0] - G[0], r)
    return {"q": s.q.tolist(), "payload": s.payload, "alpha": step.alpha, "alpha_L": step.alpha_L,
            "sym_min": step.sym_min, "rho": step.rho.tolist(), "book_drift": step.book_drift.tolist(),
            "rho_W": step.rho_W, "weighted_drift": step.weighted_drift}


def row(arm: Arm, label: str, uset: UncertainSet, est, n: int, n_exact: int) -> dict:
    t0 = time.perf_counter()
    st = design_study(uset, est, n, Q_M, KP * np.eye(arm.nv), KD * np.eye(arm.nv), E_MAX, n_exact)
    b, g = st.bounds, st.gains
    sup = {k: {"sampled": getattr(b, k).sampled, "refined": getattr(b, k).refined,
               "converged": getattr(b, k).converged, "last_step": getattr(b, k).last_step}
           for k in ("alpha", "alpha_radius", "phi", "B_M", "cond", "inertia_error", "sym_deficit", "estimate_norm",
                     "inv_phi_weighted")}
    gains = {"book_rad_s2": g.book, "book_torque_Nm": g.book_torque, "weighted": g.weighted,
             "weighted_torque_Nm": g.weighted_torque, "torque_Nm": g.torque, "exact_torque_max_Nm": st.exact_max,
             "sufficient_torque_max_Nm": st.sufficient_max, "looseness_min": st.looseness_min}
    frac = {k: st.fraction(gains[k]) for k in ("book_torque_Nm", "weighted_torque_Nm", "torque_Nm",
                                                  "exact_torque_max_Nm")}
    return {"arm": arm.name, "case": label, "estimate": est.name, "n_samples": n, "n_exact": n_exact,
            "r": g.r, "suprema": sup, "alpha_fail_fraction": b.failures.fraction,
            "sym_fail_fraction": b.sym_fail_fraction, "gains": gains, "fraction_of_min_limit": frac,
            "effort_min_Nm": st.effort_min, "effort_max_Nm": st.effort_max,
            "proof_step": demo(uset, est, b, g.r), "seconds": time.perf_counter() - t0}


def done_rows(out: Path | None, settings: dict) -> list:
    """The rows of an earlier run into ``out`` with the same ``settings``, to resume; none without one."""
    if out is None or not out.exists():
        return []
    old = json.loads(out.read_text())
    same = all(old.get(k) == v for k, v in settings.items())
    return old["rows"] if same else []


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=float, default=131072, help="Sobol samples per row (refined)")
    ap.add_argument("--exact", type=int, default=2048, help="fresh states for the exact requirement")
    ap.add_argument("--arms", default=",".join(ARMS), help="comma-separated registry names")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON (atomically)")
    args = ap.parse_args(argv)
    settings = {"link_error": LINK, "payload_com": list(COM), "Q_M": Q_M, "Kp": KP, "Kd": KD, "e_max": E_MAX,
                "n_samples": int(args.samples), "n_exact": args.exact}
    res = {"machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}", **settings,
           "rows": []}
    done = {(r["arm"], r["case"]): r for r in done_rows(args.out, settings)}
    for name in args.arms.split(","):
        arm = Arm.from_robot(name)
        for label, uset, est in cases(arm):
            if (name, label) in done:
                res["rows"].append(done[(name, label)])
                continue
            r = row(arm, label, uset, est, int(args.samples), args.exact)
            g = r["gains"]
            print(f"{name:12s} {label:34s} alpha {r['suprema']['alpha']['refined']:8.3g} "
                  f"alpha_L {r['suprema']['alpha_radius']['refined']:6.3f} sym-fail {100 * r['sym_fail_fraction']:5.1f}% "
                  f"weighted {g['weighted_torque_Nm']:9.3g} Nm  torque {g['torque_Nm']:9.3g} Nm  "
                  f"exact {g['exact_torque_max_Nm']:7.3g} Nm  ({r['seconds']:.0f} s)", flush=True)
            res["rows"].append(r)
            if args.out:
                atomic_write(args.out, lambda f: f.write(json.dumps(res, indent=1, default=float).encode()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
