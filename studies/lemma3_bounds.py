"""Study (not a timing): the refined Lemma 3 suprema and sliding gains of docs/lemma3.md's first table.

    PYTHONPATH=src python studies/lemma3_bounds.py [--samples 131072] [--arms panda,xarm7,baxter_left] [--out FILE]

Each row is one ``coop-pin bounds ARM --samples 131072 --qdd-max 1.358`` run (K_P = 100 I,
K_D = 20 I, e_max = 0.1, payload COM 5 cm beyond the EE frame, link seed 0, the default starts
and hops), made through the functions that command calls: the ``lemma3`` campaign
(:func:`~coop_pin.experiments.campaigns.run_campaign`, in this process, into a temporary store),
:func:`~coop_pin.experiments.campaigns.sweep_store_bounds` and
:func:`~coop_pin.robust.gains.sliding_gains`. Per arm: links 5 % with no payload, and links 10 %
with a 0-3 kg payload; Lambda_hat the nominal model, nominal + 1.5 kg where there is a payload
(``--estimate payload``), and the diagonal design from a 4096-sample pilot (``--estimate diagonal``).
Per quantity the JSON records whether its refinement converged (else the value is a lower bound).
The JSON is written atomically after every row; a rerun with the same ``--out`` and settings
resumes: it keeps the rows already there and computes the others.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # must precede the numpy import

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from coop_pin.experiments.campaigns import lemma3_spec, run_campaign, sweep_store_bounds  # noqa: E402
from coop_pin.model.arm import Arm  # noqa: E402
from coop_pin.model.files import atomic_write  # noqa: E402
from coop_pin.robust.gains import sliding_gains  # noqa: E402
from coop_pin.robust.sweep import HOPS, TOP_K, UncertainSet, diagonal_design  # noqa: E402
from coop_pin.robust.uncertain_models import nominal_estimate, payload_estimate  # noqa: E402

ARMS = ("panda", "xarm7", "baxter_left")
COM, Q_M, E_MAX, KP, KD, SEED = (0.0, 0.0, 0.05), 1.358, 0.1, 100.0, 20.0, 0
#: (uncertainty label, link error, payload range kg, Lambda_hat designs as ``coop-pin bounds --estimate``)
CASES = (("links 5%", 0.05, (0.0, 0.0), ("nominal", "diagonal")),
         ("links 10%, payload 0-3 kg", 0.1, (0.0, 3.0), ("nominal", "payload", "diagonal")))
#: The suprema recorded per row (fields of :class:`~coop_pin.robust.sweep.LemmaBounds`)
QUANTITIES = ("alpha", "alpha_radius", "phi", "B_M", "inertia_max", "inv_phi")


def estimate(design: str, uset: UncertainSet):
    """The Lambda_hat of ``coop-pin bounds --estimate design --seed SEED``, and the diagonal design's pilot."""
    if design == "nominal":
        return nominal_estimate(uset.nominal), None
    if design == "payload":
        return payload_estimate(uset.nominal, uset.payload_range, uset.payload_com), None
    return diagonal_design(uset, seed=SEED + 1)


def supremum(s) -> dict:
    return {"sampled": s.sampled, "refined": s.refined, "converged": bool(s.converged), "gradient": s.gradient,
            "last_step": s.last_step, "starts": s.starts, "agreeing": s.agreeing}


def row(name: str, label: str, link_error: float, payload: tuple, design: str, n: int, scratch: Path) -> dict:
    """One ``coop-pin bounds`` run: the campaign into ``scratch``, its refined bounds and the gains."""
    t0 = time.perf_counter()
    arm = Arm.from_robot(name)
    uset = UncertainSet(arm, payload, COM, link_error, seed=SEED)
    est, pilot = estimate(design, uset)
    spec = lemma3_spec(name, uset.payload_range, uset.payload_com, link_error, n, seed=SEED, estimate=design,
                       estimate_c=getattr(est, "c", 0.0), link_seed=SEED, top_k=TOP_K)
    store = scratch / f"{name}-{link_error:g}-{design}"
    run_campaign(spec, store, workers=0, progress=False)
    b = sweep_store_bounds(store, hops=HOPS)
    g = sliding_gains(b, Q_M, KP * np.eye(arm.nv), KD * np.eye(arm.nv), E_MAX)
    out = {"arm": name, "uncertainty": label, "link_error": link_error, "payload": list(payload), "estimate": design,
           "suprema": {q: supremum(getattr(b, q)) for q in QUANTITIES}, "B_m": b.B_m,
           "alpha_fail_fraction": b.failures.fraction, "K_norm": g.K_norm,
           "rho_book": g.book if np.isfinite(g.book) else None, "rho_thesis": g.thesis}
    if pilot is not None:
        out["pilot"] = {"B_m": pilot.B_m, "B_M": pilot.B_M.refined, "c": est.c}
    return {**out, "seconds": time.perf_counter() - t0}


def done_rows(out: Path | None, settings: dict) -> list:
    """The rows of an earlier run into ``out`` with the same ``settings``, to resume; none without one."""
    if out is None or not out.exists():
        return []
    old = json.loads(out.read_text())
    return old["rows"] if all(old.get(k) == v for k, v in settings.items()) else []


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=float, default=131072, help="Sobol samples per row (refined)")
    ap.add_argument("--arms", default=",".join(ARMS), help="comma-separated registry names")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON (atomically)")
    args = ap.parse_args(argv)
    settings = {"n_samples": int(args.samples), "payload_com": list(COM), "Q_M": Q_M, "Kp": KP, "Kd": KD,
                "e_max": E_MAX, "seed": SEED, "starts": TOP_K, "hops": HOPS}
    res = {"machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}", **settings,
           "rows": []}
    done = {(r["arm"], r["uncertainty"], r["estimate"]): r for r in done_rows(args.out, settings)}
    with tempfile.TemporaryDirectory() as scratch:
        for name in args.arms.split(","):
            for label, link_error, payload, designs in CASES:
                for design in designs:
                    r = done.get((name, label, design))
                    if r is None:
                        r = row(name, label, link_error, payload, design, int(args.samples), Path(scratch))
                        s = r["suprema"]
                        print(f"{name:12s} {label:26s} {design:8s} alpha {s['alpha']['refined']:.5g} "
                              f"Phi {s['phi']['refined']:.5g} B_M {s['B_M']['refined']:.5g} rho {r['rho_book']} "
                              f"converged {all(q['converged'] for q in s.values())} ({r['seconds']:.0f} s)", flush=True)
                    res["rows"].append(r)
                    if args.out and r is not done.get((name, label, design)):
                        atomic_write(args.out, lambda f: f.write(json.dumps(res, indent=1).encode()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
