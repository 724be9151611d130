"""Adaptive against non-adaptive cooperation with biased follower grasps (docs/estimation.md).

Run from the repository root::

    PYTHONPATH=src python studies/adaptive_cooperation.py [--duration 6] \
        [--out studies/results/adaptive_cooperation.json] [--work DIR] [--jobs N]
    PYTHONPATH=src python studies/adaptive_cooperation.py --cases observer --jobs 2 \
        --out studies/results/adaptive_observer.json

For the dual-Panda beam and the three-arm plate, each follower's grasp biased by 0.3 rad and
3 cm (object frame), the 1 kHz loop with position-based impedance on the Simulator, wrist F/T
noise 0.5 N / 0.02 N m (std per component; the wobble also without, ``-ideal``, and on the beam
at half that std, ``-half-noise``, to see what the internal-wrench floor scales with): an
exciting motion (``wobble``, two axes) and a non-exciting one (``swing``, one axis), each
without and with online adaptation, all with the blended start of ``run_adaptive``
(``START_BLEND`` s from the measured poses, estimator started when it ends). Per run: the
times after which the estimation errors stay below 1 mrad / 1 mm, the internal wrench (3.10)
and object pose error over the last second, when the estimator updated; per pair: the internal
wrench ratio and the time after which the adaptive internal force stays below 1 % of the
non-adaptive one. Two plants: the loop's default (Baumgarte-stabilized closure, ``baumgarte``)
and one projected onto the closure every step (``projected``), which shows how much of the
remaining estimation error is the simulated grasp's own drift; and, as the floor of the
internal wrench, the same runs with exact grasps (``exact``). ``--cases observer``: the beam's
wobble with raw readings and with the controllers fed the wrenches of the chain's wrench
observer (``-filtered``, :class:`coop_pin.control.wrench_filter.ObjectWrenchFilter` with its
defaults), on both plants and on MuJoCo (``mujoco``, the stiff weld), the adaptive runs also with
the estimates pulled toward the measured closure (``-closure``, ``run_adaptive(...,
closure_time_constant=CLOSURE_TIME_CONSTANT)``, docs/estimation.md). Each run is written to
``--work`` as it finishes (atomically) and reused by a rerun, so an interrupted study resumes
(``--jobs``: runs in parallel processes); the summary goes to ``--out``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import multiprocessing  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from coop_pin import load_scenario  # noqa: E402
from coop_pin.control.loop import ForceTorqueSensor  # noqa: E402
from coop_pin.control.task_run import LoopSettings  # noqa: E402
from coop_pin.control.tasks import make_oscillation  # noqa: E402
from coop_pin.experiments.adaptive_cooperation import START_BLEND, follower_bias, run_adaptive, settling_time  # noqa: E402
from coop_pin.model.errors import CoopPinError  # noqa: E402

ROBOTS = Path(__file__).resolve().parents[1] / "robots"
SCENARIOS = ("dual_panda_beam", "tri_hetero_plate")
MOTIONS = ("wobble", "swing")
ROTATION_BIAS, DISPLACEMENT_BIAS = 0.3, 0.03                      # rad, m per follower (follower_bias)
NOISE_STD = [0.5, 0.5, 0.5, 0.02, 0.02, 0.02]                     # N, N m
NOISE_SCALE = {"ideal": 0.0, "half-noise": 0.5}              # case suffix -> factor on NOISE_STD (others 1)
CLOSURE_TIME_CONSTANT = 0.01                  # s, of the pull toward the measured closure (suffix "closure")
SERIES_EVERY = 10                             # periods between stored samples (the summary keeps every 2nd)
SMOOTH = 10                       # stored samples (100 ms) of the moving mean in the 1 % settling time


def _none_if_nan(x: float):
    return None if not np.isfinite(x) else float(x)


MODES = ("fixed", "adaptive")
PLANTS = ("baumgarte", "projected")


def _plant(system, plant: str):
    """None (the Simulator of the loop settings) or, for ``"mujoco"``, MuJoCo with its stiff weld
    (docs/mujoco.md; on the default soft weld the adaptive loop diverged at about 1.7 s, raw and observed)."""
    if plant != "mujoco":
        return None
    from coop_pin.interop.mujoco import PRESETS
    from coop_pin.interop.mujoco.plant import MujocoPlant
    return MujocoPlant(system, PRESETS["stiff"])


def run_case(scenario: str, motion: str, mode: str, plant: str, duration: float, noise: float = 1.0,
             filtered: bool = False, closure: bool = False) -> dict:
    """One run's summary and down-sampled series (JSON-ready); ``mode`` is ``fixed``,
    ``adaptive`` or ``exact`` (no bias, no adaptation); ``plant`` ``baumgarte``, ``projected`` or
    ``mujoco``; ``noise``: factor on NOISE_STD; ``filtered``: the wrench observer's defaults;
    ``closure``: the estimates pulled toward the measured closure (CLOSURE_TIME_CONSTANT)."""
    system = load_scenario(ROBOTS / f"{scenario}.toml")
    task = make_oscillation(motion, system.object_pose(system.q0), duration)
    scale = 0.0 if mode == "exact" else 1.0
    t0 = time.perf_counter()
    run = run_adaptive(system, task, duration,
                       *follower_bias(system.N - 1, scale * ROTATION_BIAS, scale * DISPLACEMENT_BIAS),
                       adapt=mode == "adaptive", settings=LoopSettings(project=plant == "projected"),
                       sensor=ForceTorqueSensor(noise_std=np.array(NOISE_STD) * float(noise), seed=1),
                       wrench_filter={} if filtered else None, plant=_plant(system, plant),
                       closure_time_constant=CLOSURE_TIME_CONSTANT if closure else None)
    wall = time.perf_counter() - t0
    last = run.t >= run.t[-1] - 1.0
    upd = np.flatnonzero(run.excited)
    s = slice(None, None, SERIES_EVERY)
    return {
        "scenario": scenario, "motion": motion, "mode": mode, "plant": plant, "ft_noise": noise > 0, "ft_noise_scale": noise,
        "wrench_filter": filtered, "closure_time_constant_s": CLOSURE_TIME_CONSTANT if closure else None,
        "start_blend_s": START_BLEND, "duration_s": duration, "wall_s": wall,
        "settle_rotation_1mrad_s": _none_if_nan(settling_time(run.t, run.rotation_error, 1e-3)),
        "settle_displacement_1mm_s": _none_if_nan(settling_time(run.t, run.displacement_error, 1e-3)),
        "rotation_error_final_rad": run.rotation_error[-1].tolist(),
        "displacement_error_final_m": run.displacement_error[-1].tolist(),
        "internal_force_last_s_mean_N": float(run.internal_force[last].mean()),
        "internal_torque_last_s_mean_Nm": float(run.internal_torque[last].mean()),
        "orientation_error_last_s_max_rad": float(run.orientation_error[last].max()),
        "position_error_last_s_max_m": float(run.position_error[last].max()),
        "excited_fraction": float(run.excited.mean()),
        "first_update_s": float(run.t[upd[0]]) if len(upd) else None,
        "last_update_s": float(run.t[upd[-1]]) if len(upd) else None,
        "series": {"t": run.t[s].tolist(), "rotation_error": run.rotation_error[s].max(1).tolist(),
                   "displacement_error": run.displacement_error[s].max(1).tolist(),
                   "internal_force": run.internal_force[s].tolist(), "internal_torque": run.internal_torque[s].tolist(),
                   "orientation_error": run.orientation_error[s].tolist(),
                   "position_error": run.position_error[s].tolist(), "excited": run.excited[s].tolist()},
    }


def _write_json(path: Path, data, indent: int | None = 1) -> None:
    """Write atomically: a temporary file in the same folder, then rename (mode 644)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as f:
        json.dump(data, f, indent=indent)
    os.chmod(f.name, 0o644)
    os.replace(f.name, path)


def _compact(run: dict) -> dict:
    """The run with its series every 20 ms, rounded to 4 significant digits (a small committed file)."""
    series = {k: [v if isinstance(v, bool) else float(f"{v:.4g}") for v in vals[::2]]
              for k, vals in run["series"].items()}
    return {**run, "series": series}


def _pair(fixed: dict, adaptive: dict, exact: dict | None) -> dict:
    """Adaptive against non-adaptive: internal wrench ratios, time to 1 % of the fixed level,
    and the exact-grasp floor as a fraction of the fixed level (the settling time is that of a
    100 ms moving mean of the adaptive internal force)."""
    ref = fixed["internal_force_last_s_mean_N"]
    t = np.array(adaptive["series"]["t"])[SMOOTH - 1:]                    # trailing mean: window end
    f = np.convolve(adaptive["series"]["internal_force"], np.ones(SMOOTH) / SMOOTH, mode="valid")
    return {
        "scenario": fixed["scenario"], "motion": fixed["motion"], "plant": fixed["plant"],
        "ft_noise": fixed["ft_noise"], "ft_noise_scale": fixed["ft_noise_scale"],
        "wrench_filter": fixed.get("wrench_filter", False),
        "exact_grasp_internal_force_ratio_last_s": None if exact is None else exact["internal_force_last_s_mean_N"] / ref,
        "internal_force_ratio_last_s": adaptive["internal_force_last_s_mean_N"] / ref,
        "internal_torque_ratio_last_s": adaptive["internal_torque_last_s_mean_Nm"] / fixed["internal_torque_last_s_mean_Nm"],
        "settle_internal_force_1pct_s": _none_if_nan(settling_time(t, f, 0.01 * ref)),   # 100 ms moving mean
        "orientation_error_last_s_max_rad": [fixed["orientation_error_last_s_max_rad"],
                                             adaptive["orientation_error_last_s_max_rad"]],
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=6.0)
    parser.add_argument("--out", type=Path, default=Path("studies/results/adaptive_cooperation.json"))
    parser.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "coop_pin_adaptive_runs")
    parser.add_argument("--cases", choices=("all", "observer"), default="all",
                        help="observer: only the beam's wobble with raw and observed wrenches (OBSERVER_CASES)")
    parser.add_argument("--jobs", type=int, default=1, help="runs computed in parallel processes")
    args = parser.parse_args(argv)
    cases = OBSERVER_CASES if args.cases == "observer" else _all_cases()
    keys = [_key(case, args.duration) for case in cases]
    missing = [(c, args.work / f"{k}.json", args.duration) for c, k in zip(cases, keys) if not (args.work / f"{k}.json").exists()]
    with multiprocessing.get_context("spawn").Pool(max(1, args.jobs)) as pool:
        for key in pool.imap_unordered(_compute, missing):
            print("computed", key, flush=True)
    runs = {}
    for key in keys:
        runs[key] = json.loads((args.work / f"{key}.json").read_text())
        print(key, {k: v for k, v in runs[key].items() if k != "series"}, flush=True)
    pairs = [_pair(runs[k], runs[k.replace("-fixed-", "-adaptive-")], runs.get(k.replace("-fixed-", "-exact-")))
             for k in runs if "-fixed-" in k]
    command = "PYTHONPATH=src python studies/adaptive_cooperation.py --duration " + f"{args.duration:g}" + \
        ("" if args.cases == "all" else f" --cases {args.cases}")
    _write_json(args.out, {
        "machine": f"{platform.machine()} {os.cpu_count()} cores, Python {platform.python_version()}",
        "command": command,
        "settings": {"rate_hz": 1000.0, "controller": "position_impedance", "rotation_bias_rad": ROTATION_BIAS,
                     "displacement_bias_m": DISPLACEMENT_BIAS, "ft_noise_std": NOISE_STD,
                     "estimator": "RecursiveGraspEstimator defaults", "start_blend_s": START_BLEND,
                     "estimator_start_s": START_BLEND, "wrench_observer": "ObjectWrenchFilter defaults"},
        "pairs": pairs, "runs": {k: _compact(r) for k, r in runs.items()}}, indent=None)


def _key(case, duration: float) -> str:
    return "-".join(case[:4]) + f"-{duration:g}s-blend{START_BLEND:g}s" + "".join(f"-{c}" for c in case[4:])


def _compute(job) -> str:
    """Run one case and write it to its part file (atomically); return its key."""
    case, part, duration = job
    try:
        run = run_case(*case[:4], duration, noise=float(np.prod([NOISE_SCALE.get(c, 1.0) for c in case[4:]])),
                       filtered="filtered" in case[4:], closure="closure" in case[4:])
    except CoopPinError as exc:                                              # a diverged loop is a result
        run = dict(zip(("scenario", "motion", "mode", "plant"), case), wrench_filter="filtered" in case[4:],
                   closure_time_constant_s=CLOSURE_TIME_CONSTANT if "closure" in case[4:] else None,
                   failed=f"{type(exc).__name__}: {exc}")
    _write_json(part, run)
    return part.stem


#: the beam's wobble with raw and observed wrenches: MuJoCo (adaptive, exact grasps), the projected
#: Simulator (the same), the Baumgarte-stabilized one (also the fixed biased grasps); the adaptive
#: runs also with the estimates pulled toward the measured closure
OBSERVER_CASES = [(SCENARIOS[0], "wobble", md, pl, *f, *c) for pl in ("mujoco", "projected", "baumgarte")
                  for md in ((*MODES, "exact") if pl == "baumgarte" else ("adaptive", "exact"))
                  for c in (((), ("closure",)) if md == "adaptive" else ((),)) for f in ((), ("filtered",))]


def _all_cases() -> list:
    """The cases of the main table of docs/estimation.md."""
    cases = [(sc, mo, md, pl) for sc in SCENARIOS for mo in MOTIONS for pl in PLANTS for md in MODES]
    cases += [(sc, "wobble", "exact", pl) for sc in SCENARIOS for pl in PLANTS]
    cases += [(sc, "wobble", md, "baumgarte", "ideal") for sc in SCENARIOS for md in (*MODES, "exact")]
    cases += [(SCENARIOS[0], "wobble", md, "baumgarte", "half-noise") for md in (*MODES, "exact")]
    return cases


if __name__ == "__main__":
    main()
