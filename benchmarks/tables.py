"""The tables of README.md and docs/*.md, generated from benchmarks/results/*.json (timings) and
studies/results/*.json (studies).

    python benchmarks/tables.py           # rewrite every table between its markers
    python benchmarks/tables.py --check   # exit 1 if a document's table differs from its JSON

A table sits in a document between ``<!-- table: NAME -->`` and ``<!-- end table -->``; NAME is a
key of :data:`TABLES`. Nothing between the markers is written by hand: edit the JSON (by
rerunning its benchmark) or the formatter here, then rerun this script. Each table comes from
one results file, i.e. one benchmark run on one machine, which the line under the table names:
numbers quoted side by side are comparable.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
STUDY_RESULTS = ROOT / "studies" / "results"
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"(<!-- table: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- end table -->)", re.S)


def _load(name: str) -> dict:
    """The results file ``name``: a timing's in benchmarks/results/, else a study's in studies/results/."""
    path = RESULTS / name
    return json.loads((path if path.exists() else STUDY_RESULTS / name).read_text(encoding="utf-8"))


def _table(header: list[str], rows: list[list[str]], source: str, machine: str | None = None) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    note = f"From `{source}`" + (f"; {machine}" if machine else "") + "."
    return "\n".join(lines) + "\n\n" + note + "\n"


def _machine(m: dict) -> str:
    parts = [m.get("cpu"), f"{m['cores']} cores" if "cores" in m else None,
             *(f"{k} {m[k]}" for k in ("python", "numpy", "pinocchio") if k in m)]
    return "machine: " + ", ".join(p for p in parts if p)


def agreement_states() -> str:
    d = _load("agreement.json")
    rows = [[name, *(" / ".join(f"{s['states'][m][k]:.1e}" for k in ("wrenches", "ddq", "object_acceleration"))
                     for m in ("kkt", "pinocchio"))] for name, s in d["scenarios"].items()]
    return _table(["scenario", "kkt", "pinocchio"], rows, "studies/results/agreement.json")


def agreement_runs() -> str:
    d = _load("agreement.json")
    rows = []
    for name, s in d["scenarios"].items():
        for run in ("torque_driven", "passive"):
            if run in s:
                r = s[run]
                rows.append([f"{name} ({run.replace('_', '-')})", *(f"{r[k]:.1e}" for k in (
                    "max_dq_kkt", "max_dq_pinocchio", "residual_none", "residual_baumgarte", "residual_projection"))])
    header = ["run", "max dq kkt (rad)", "max dq pinocchio (rad)", "residual, none", "residual, Baumgarte",
              "residual, projection"]
    return _table(header, rows, "studies/results/agreement.json")


def dynamics_timings() -> str:
    d = _load("bench_dynamics.json")
    rows = [[str(r["N"]), *(f"{r['us'][m]:.1f}" for m in ("gauss", "kkt", "pinocchio")),
             f"{r['raw_constraintDynamics_us']:.1f}", f"{r['gauss/pinocchio']:.2f}", f"{r['gauss/kkt']:.2f}",
             ", ".join(f"{r['check_regular_us'][m]:.0f}" for m in ("gauss", "kkt", "pinocchio"))]
            for r in d["arms"]]
    header = ["N arms", "gauss (us)", "kkt (us)", "pinocchio (us)", "of which constraintDynamics (us)",
              "gauss / pinocchio", "gauss / kkt", "check_regular adds: gauss, kkt, pinocchio (us)"]
    return _table(header, rows, "benchmarks/results/bench_dynamics.json", _machine(d["machine"]))


def object_level() -> str:
    d = _load("bench_dynamics.json")
    rows = [[str(r["N"]), f"{r['solve_us']:.1f}", f"{r['rk4_step_us']:.1f}"] for r in d["object_level"]]
    return _table(["N end effectors", "Gauss solve (us)", "RK4 step (us)"], rows,
                  "benchmarks/results/bench_dynamics.json", _machine(d["machine"]))


def closed_loop() -> str:
    d = _load("closed_loop.json")
    rows = [[f"10 s of `lift` at 1 kHz, `{name}`: plant {c['plant']}, controllers and coordinator {c['controllers']}: "
             "wall (s)",
             f"{c['wall_median_s']:.2f}", f"{c['wall_min_s']:.2f}"] for name, c in d["loops"].items()]
    rows += [[f"same, `{name}`: CPU (s)", f"{c['cpu_median_s']:.2f}", f"{c['cpu_min_s']:.2f}"]
             for name, c in d["loops"].items()]
    parts = [("plant step, Pinocchio", "plant_step_pinocchio"),
             ("plant step, Pinocchio with regularity check", "plant_step_pinocchio_checked"),
             ("plant step, compiled Gauss (with regularity check)", "plant_step_gauss"),
             ("both arm controllers, Python", "controllers_python"),
             ("both arm controllers, compiled", "controllers_compiled"),
             ("coordinator, Python", "coordinator_python"),
             ("coordinator, compiled", "coordinator_compiled")]
    rows += [[f"per period: {label} (us)", f"{d[key + '_median_us']:.0f}", f"{d[key + '_min_us']:.0f}"]
             for label, key in parts]
    rows.append(["`fast` / `reference`, wall", f"{d['fast/reference_median']:.2f}x", ""])
    return _table(["quantity", "median", "min"], rows, "benchmarks/results/closed_loop.json", f"machine: {d['machine']}")


def closed_loop_profile() -> str:
    d = _load("closed_loop.json")
    per = d["fast_per_period_us"]
    rows = [[f"per period: {k.replace('_min', ' (min)').replace('_', ' ')}", f"{v:.0f} us", ""] for k, v in per.items()]
    rows += [[f"`{p['function']}`", f"{100 * p['own_share']:.1f} %", f"{100 * p['cumulative_share']:.1f} %"]
             for p in d["fast_profile"]]
    return _table(["where the `fast` loop's time goes", "own", "cumulative"], rows,
                  "benchmarks/results/closed_loop.json", f"machine: {d['machine']}")


def openblas() -> str:
    d = _load("openblas.json")
    rows = [[name, f"{c['one_thread_us']:.1f}", f"{c['default_us']:.1f}", f"{c['default_over_one_thread']:.2f}"]
            for name, c in d["cases"].items()]
    return _table(["case", "1 thread (us)", "default threads (us)", "default / 1 thread"], rows,
                  "benchmarks/results/openblas.json", _machine(d["machine"]))


def mujoco_side_by_side() -> str:
    """Per scenario: MuJoCo's speed against coop_pin's exact step, and its default weld's error."""
    d = _load("bench_mujoco.json")
    rows = []
    for name, s in d["scenarios"].items():
        us, ratio, weld = s["timings"]["us"], s["timings"]["ratios"], s["soft_weld"]
        rows.append([name, f"{us['mj_step euler']:.1f}", f"{us['coop_pin step loop plant (pinocchio, euler, baumgarte)']:.1f}",
                     f"{ratio['coop_pin loop plant / mj_step euler']:.1f}x",
                     f"{100 * weld['default rest']['wrench_rel']:.0f} % / {100 * weld['default moving']['wrench_rel']:.0f} %",
                     f"{max(weld[k]['rigid_limit_wrench_abs'] for k in weld if 'rigid_limit_wrench_abs' in weld[k]):.0e} N"])
    header = ["scenario", "mj_step, Euler (us)", "coop_pin exact step (us)", "coop_pin / MuJoCo",
              "default weld: wrench error at rest / moving", "MuJoCo rigid limit vs coop_pin"]
    return _table(header, rows, "benchmarks/results/bench_mujoco.json", _machine(d["machine"]))


def mujoco_welds_held() -> str:
    """The largest weld rotation per weld setting at rest under the least-torque plan's squeeze."""
    d = _load("mujoco_welds.json")
    held = [r for r in d["held"] if r["steps"] == max(r["steps"] for r in d["held"])]
    brief = [r for r in d["held"] if r not in held]

    def label(r) -> str:
        s = r["settings"]
        if s["exact_diagonal"]:
            return "`stiff` + `diagexact`"
        return f"{s['solref'][0]:g}, {s['solimp'][1]:g}" + (" (`stiff`)" if r["name"] == "stiff" else "")

    rows = [["weld rotation, mrad", *(_sig(1e3 * r["squeezed"]["weld_rot_rad"]) for r in held)]]
    f, t = math.hypot(*d["squeeze_ee1"][:3]), math.hypot(*d["squeeze_ee1"][3:])
    note = (f"squeeze {f:.1f} N / {t:.1f} N m on EE 1, {held[0]['steps'] * d['step']:g} s at {1e3 * d['step']:g} ms; "
            f"weld translation at most {1e6 * max(r['squeezed']['weld_trans_m'] for r in held):.2g} um, without the "
            f"squeeze at most {1e6 * max(r['unsqueezed']['weld_trans_m'] for r in held):.2g} um and "
            f"{_sig(1e3 * max(r['unsqueezed']['weld_rot_rad'] for r in held), 2)} mrad")
    note += "".join(f"; MuJoCo's {r['name']} weld: {1e3 * r['squeezed']['weld_rot_rad']:.0f} mrad in "
                    f"{r['steps'] * d['step']:g} s, the joints moved by up to {r['squeezed']['joint_move_rad']:.2f} rad "
                    f"and at {r['squeezed']['joint_speed_rad_s']:.1f} rad/s" for r in brief)
    tight = [r for r in d["held"] if "squeezed_tight_solver" in r]
    change = max(abs(r["squeezed_tight_solver"]["weld_rot_rad"] / r["squeezed"]["weld_rot_rad"] - 1) for r in tight)
    note += (f"; {d['tight_solver'][0]} solver iterations at tolerance {d['tight_solver'][1]:g} change the rotation of "
             f"the {', '.join(r['name'] for r in tight)} welds by at most {change:.0e} relative")
    return _table(["weld `timeconst` s, `d`", *map(label, held)], rows, "studies/results/mujoco_welds.json", note)


#: The weld settings of studies/mujoco_welds.py's executed plan, as docs/mujoco.md names them.
WELD_LABELS = {"default": "MuJoCo's default", "timeconst 0.002": "`timeconst` 0.002, default `solimp`",
               "d 0.9999": "default `solref`, `d` = 0.9999", "stiff": "`stiff` (the plant's default)",
               "stiff, rk4": "`stiff`, RK4", "stiff + diagexact": "`stiff` + `diagexact`"}


def mujoco_welds_executed() -> str:
    """The least-torque lift plan executed on MuJoCo per weld setting: error, weld rotation, squeeze."""
    d = _load("mujoco_welds.json")

    def mm(x: float) -> str:
        return f"{1e3 * x:.1f}" if x >= 1e-3 else f"{1e3 * x:.2f}"

    def internal(r) -> str:
        return f"{r['internal_force_peak']:.1f} N / {r['internal_torque_peak']:.1f} N m"

    exact = next(r for r in d["executed"] if r["settings"] is None)
    rows = [[WELD_LABELS[r["name"]], mm(r["final_position_error"]), mm(r["peak_position_error"]),
             _sig(1e3 * r["weld_rot_rad"], 2), internal(r)] for r in d["executed"] if r["settings"] is not None]
    unsqueezed = [r["least_internal"]["final_position_error"] for r in d["executed"] if r["settings"] is not None]
    note = (f"knots of {1e3 * d['dt']:g} ms; the exact plant: {mm(exact['final_position_error'])} mm final, "
            f"{mm(exact['peak_position_error'])} mm peak, {internal(exact)}; the least-internal plan on these welds: "
            f"{mm(min(unsqueezed))} to {mm(max(unsqueezed))} mm final")
    return _table(["weld", "final mm", "peak mm", "weld rotation mrad", "internal force / torque peak"], rows,
                  "studies/results/mujoco_welds.json", note)


def compiled_core() -> str:
    """The compiled Gauss call, batch and step against the Python reference, Pinocchio and MuJoCo, one run."""
    d = _load("bench_compiled.json")
    rows = [[f"gauss call, N = {g['N']} arms", f"{g['us']['public']:.1f} us", f"{g['us']['python_reference']:.1f} us",
             f"`pin.constraintDynamics` {g['us']['constraintDynamics']:.1f} us",
             f"{g['public/constraintDynamics']:.2f}x (kernel alone {g['kernel/constraintDynamics']:.2f}x)"]
            for g in d["gauss"]]
    s = d["step"]
    rows.append(["exact step: Euler + Baumgarte", f"{s['us']['euler_step']:.1f} us", "",
                 f"MuJoCo `mj_step` Euler {s['us']['mj_step_euler']:.1f} us", f"{s['euler/mj_euler']:.2f}x"])
    rows.append(["exact step: RK4 + projection", f"{s['us']['rk4_projected_step']:.1f} us", "",
                 f"MuJoCo `mj_step` RK4 {s['us']['mj_step_rk4']:.1f} us", f"{s['rk4/mj_rk4']:.2f}x"])
    b = d["batch"]
    rows.append([f"batched gauss, N = {b['N']}, one thread", f"{b['states_per_s'] / 1e3:.0f}k states/s", "", "", ""])
    return _table(["compiled core", "median", "Python reference", "library", "compiled / library"], rows,
                  "benchmarks/results/bench_compiled.json", _machine(d["machine"]))


def lemma3_sweep() -> str:
    """The 10^6-sample Lemma 3 sweep on one core with the compiled kernel, and one chunk side by side."""
    d = _load("bench_sweep.json")
    c, s = d["chunk"], d["sweep"]
    us = c["us_per_sample"]
    rows = [[f"one chunk ({c['samples']} samples), per sample", f"{us['kernel']:.2f} us", f"{us['reference']:.2f} us",
             f"{c['reference/kernel']:.2f}x faster"],
            ["floor: the estimate's crba + rnea alone, per sample", f"{c['floor_us']:.2f} us", "",
             f"kernel {c['kernel/floor']:.2f}x the floor"]]
    if c.get("avx2"):
        base = us["kernel: binding call, baseline instruction set (portable=True)"]
        rows += [["the kernel's baseline copy (no AVX2), per sample", f"{base:.2f} us", "",
                  f"AVX2 copy {base / us['kernel: binding call']:.2f}x faster"]]
    rows += [[f"sweep of {s['samples']:.0e} samples (campaign + refinement), CPU (wall)",
              f"{s['cpu_s']:.1f} s ({s['wall_s']:.1f} s)", "", ""]]
    return _table(["Lemma 3 sweep, " + d["robot"] + ", one core", "compiled kernel", "Python reference", "ratio"],
                  rows, "benchmarks/results/bench_sweep.json", _machine(d["machine"]))


def lift_campaign() -> str:
    """Success rate and median final position error over the lift campaign's 2-D grid."""
    d = _load("lift_campaign.json")
    (xa, xs), (ya, ys) = d["grid"].items()
    cell = {(row[xa], row[ya]): row for row in d["rows"]}

    def fmt(row) -> str:
        if not row["done"]:
            return "-"
        err = row["position_error_final_median"]
        return f"{row['success_rate']:.0%} ({'nan' if err is None else f'{1e3 * err:.1f}'})"

    rows = [[f"{y:g}", *(fmt(cell[(x, y)]) for x in xs)] for y in ys]
    note = (f"{d['done']}/{d['n_jobs']} runs done ({d['draws']} per point), {d['failed']} failed; success: final "
            f"|e_p| <= {1e3 * d['settings']['success_tolerance']:g} mm; cell: success rate (median final |e_p|, mm); "
            f"{d['job_cpu_seconds_total'] / 60:.0f} CPU-minutes of jobs")
    return _table([f"{ya} \\ {xa}", *(f"{x:g}" for x in xs)], rows,
                  "studies/results/lift_campaign.json", note)


def lift_stiffness() -> str:
    """The lift campaign's median final error per payload (zero bias) against its static predictions."""
    d = _load("lift_stiffness.json")
    rows = [[f"{r['payload_mass']:g}", f"{1e3 * r['campaign_median']:.2f}", f"{1e3 * r['predicted_median']:.2f}",
             f"{1e3 * r['theorem5']:.2f}"] for r in d["rows"]]
    rows.append(["slope (mm/kg)", f"{1e3 * d['campaign_slope']:.2f}", f"{1e3 * d['predicted_slope']:.2f}",
                 f"{1e3 * d['theorem5_slope']:.2f}"])
    note = (f"K_P = {d['kp']:g} 1/s^2, k* = {d['k_star']:g} N/m; with exact models the loop sags "
            f"{1e3 * d['exact_loop_slope']:.2f} mm/kg at the end of the run, the prediction "
            f"{1e3 * d['exact_prediction_slope']:.2f} mm/kg")
    return _table(["payload (kg)", "campaign median (mm)", "impedance + joint PD in series (mm)",
                   "Theorem 5, g m / k* (mm)"], rows, "studies/results/lift_stiffness.json", note)


def ident_campaign() -> str:
    """Median +- standard deviation of the identified (3.53) m*, d*, k* per grid point."""
    d = _load("ident_campaign.json")
    axes = list(d["grid"])

    def pm(row, q: str) -> str:
        med, std = row[f"{q}_median"], row[f"{q}_std"]
        return "-" if med is None else f"{med:.4g} +- {'nan' if std is None else f'{std:.2g}'}"

    rows = [[*(f"{row[a]:g}" for a in axes), f"{row['done']}/{row['runs']}",
             *(pm(row, q) for q in ("mass", "damping", "stiffness"))] for row in d["rows"]]
    note = (f"{d['done']}/{d['n_jobs']} pushes done, {d['failed']} failed; {d['settings']['duration']:g} s at "
            f"{d['settings']['rate']:g} Hz, K_P = {d['settings']['kp']:g}; {d['job_cpu_seconds_total'] / 60:.0f} "
            "CPU-minutes of jobs")
    return _table([*axes, "done", "m* (kg)", "d* (N s/m)", "k* (N/m)"], rows,
                  "studies/results/ident_campaign.json", note)


def campaign_scaling() -> str:
    """Jobs/s of one Lemma 3 campaign serially and on 1 and 2 local Dask workers, and the estimate."""
    d = _load("campaigns.json")
    names = {"serial": "serial, in process", "local-1": "LocalCluster, 1 worker", "local-2": "LocalCluster, 2 workers"}
    rows = [[names[k], f"{c['jobs_per_s']:.2f}", f"{c['job_median_s']:.2f} s", f"{1e3 * c['overhead_per_job_s']:.0f} ms"]
            for k, c in d["configurations"].items()]
    rows.append(["2 workers / 1 worker", f"{d['ratio_2_over_1']:.2f}x", "", ""])
    rows.append(["10^8 samples on 100 cores (estimate)", f"{d['estimate_1e8_on_100_cores_s']:.0f} s", "",
                 f"one core: {d['estimate_1e8_one_core_h']:.1f} h"])
    return _table(["configuration", "jobs/s", "job median", "overhead per job"], rows,
                  "benchmarks/results/campaigns.json", "machine: " + re.sub(r", load average [^,]*", "", d["machine"]))


def adaptive_observer() -> str:
    """The beam's wobble with raw F/T readings and with the chain's wrench observer fed back."""
    d = _load("adaptive_observer.json")
    runs = d["runs"]
    ref = next(r for r in runs.values() if r["mode"] == "fixed" and not r["wrench_filter"])
    grasps = {"fixed": "biased, fixed", "adaptive": "biased, adapted", "exact": "exact"}
    plants = {"mujoco": "MuJoCo, stiff weld", "projected": "projected", "baumgarte": "Baumgarte"}

    def settle(x) -> str:
        return "never" if x is None else f"{x:.2f} s"

    def estimates(r) -> str:
        closure = r.get("closure_time_constant_s")
        return "" if r["mode"] != "adaptive" else "twists" if closure is None else f"twists + closure ({closure:g} s)"

    rows = []
    for r in runs.values():
        head = [plants[r["plant"]], grasps[r["mode"]], estimates(r), "observer" if r["wrench_filter"] else "raw F/T"]
        if "failed" in r:
            rows.append([*head, r["failed"], "", "", "", ""])
            continue
        f = r["internal_force_last_s_mean_N"]
        est = r["mode"] == "adaptive"
        rows.append([*head, settle(r["settle_rotation_1mrad_s"]) if est else "", settle(r["settle_displacement_1mm_s"]) if est else "",
                     f"{f:.4f} N", f"{100 * f / ref['internal_force_last_s_mean_N']:.2f} %",
                     f"{r['orientation_error_last_s_max_rad']:.4f} rad"])
    note = (f"F/T noise {d['settings']['ft_noise_std'][0]:g} N / {d['settings']['ft_noise_std'][3]:g} N m; "
            f"internal force: last-second mean; %: of the fixed biased grasps' {ref['internal_force_last_s_mean_N']:.2f} N "
            f"(Baumgarte, raw); {d['machine']}")
    return _table(["plant", "grasps", "estimates from", "wrenches fed back", "rotation < 1 mrad", "displacement < 1 mm",
                   "internal force", "of fixed", "object orientation error"], rows,
                  "studies/results/adaptive_observer.json", note)


def theorem7_credited() -> str:
    """Per run of the hold study: the observed sag, Theorem 7 with the term as a disturbance and with
    its in-layer part credited as stiffness and damping, in norms, per axis and per axis with the low-pass
    split (docs/lemma3.md section 7)."""
    d = _load("designs_cooperative_sim.json")
    rows = []
    for label, r in d["runs"].items():
        if "failed" in r:
            rows.append([label, "failed", "", "", "", "", "", "", ""])
            continue
        c, m = r["theorem7_credited"], r["theorem7_measured_h"]
        rows.append([label, f"{1e3 * r['max_dp_m']:.2f} mm, {1e3 * r['max_dtheta_rad']:.3f} mrad",
                     f"{1e3 * m['position_m']:.1f} mm, {m['rotation_rad']:.3g} rad",
                     f"{1e3 * c['position_m']:.1f} mm, {1e3 * c['rotation_rad']:.1f} mrad",
                     f"{1e3 * c['axis_position_m']:.2f} mm, {1e3 * c['axis_rotation_rad']:.3f} mrad",
                     f"{c['axis_position_m'] / r['max_dp_m']:.1f}x, {c['axis_rotation_rad'] / r['max_dtheta_rad']:.1f}x",
                     f"{1e3 * c['split_position_m']:.2f} mm, {1e3 * c['split_rotation_rad']:.3f} mrad",
                     f"{c['split_position_m'] / r['max_dp_m']:.2f}x, {c['split_rotation_rad'] / r['max_dtheta_rad']:.2f}x",
                     f"{100 * r['in_layer_fraction']:.1f} %"])
    return _table(["controller, layer epsilon", "max observed ||dp||, ||dtheta||", "Theorem 7, measured h",
                   "credited, norms: ||dp||, ||dtheta|| <=", "credited, per axis: ||dp||, ||dtheta|| <=",
                   "per axis / observed", "per axis, low-pass split: ||dp||, ||dtheta|| <=", "split / observed",
                   "time in layer"], rows,
                  "studies/results/designs_cooperative_sim.json", d["machine"])


def _sig(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, trailing zeros kept, exponents as ``2.07e3``."""
    text = f"{x:#.{digits}g}".rstrip(".")
    if "e" in text:
        mantissa, power = text.split("e")
        text = f"{mantissa}e{int(power)}"
    return text


def _multiple(x: float) -> str:
    """A multiple of a torque limit: two significant digits, whole numbers from 10 to 1000."""
    return _sig(x, 2) if x >= 1000 or x < 1 else f"{x:.0f}" if x >= 10 else f"{x:#.2g}"


def _length(x: float) -> str:
    """A length in metres to 3 significant digits: in mm below 1 m, in m above."""
    return f"{_sig(1e3 * x)} mm" if x < 1 else f"{_sig(x)} m"


def lemma3_proof_step() -> str:
    """Lemma 3's proof step per arm at the refined state of most indefinite sym(Lambda^-1 Lambda_hat),
    nominal model (docs/lemma3.md, Beyond Lemma 3, section 1)."""
    d = _load("designs.json")
    steps = {r["arm"]: r["proof_step"] for r in d["rows"] if r["case"] == "payload 0-3 kg, nominal"}
    rows = [[arm, _sig(p["alpha"]), _sig(p["alpha_L"]), _sig(p["sym_min"]), ", ".join(map(_sig, p["book_drift"])),
             _sig(p["rho_W"]), _sig(p["weighted_drift"])] for arm, p in steps.items()]
    rhos = ", ".join(f"{x:g}" for x in next(iter(steps.values()))["rho"])
    return _table(["arm", "alpha", "alpha_L", "lambda_min(sym)", f"s of (3.72) at rho = {rhos}", "rho_W",
                   "s of the weighted design at rho_W"], rows, "studies/results/designs.json", d["machine"])


def designs_tracking() -> str:
    """One true Panda with an unknown 2 kg tracked by each controller (docs/lemma3.md, section 4)."""
    d = _load("designs_tracking.json")
    names = {"computed torque (nominal)": "computed torque (nominal, no robust term)",
             "PD + gravity (nominal)": "PD + gravity (constant Lambda(q0), nominal gravity)",
             "weighted": "weighted", "torque": "torque-level (T1)"}
    rows = []
    for label, r in d["runs"].items():
        name, _, layer = label.partition(", epsilon ")
        finite = r["finite"]
        rows.append([names[name], layer or "-", _sig(r["ultimate"]) if finite else "diverges",
                     "-" if r["predicted"] is None else _sig(r["predicted"]),
                     f"{r['peak_tau_over_limit']:.2f}" if finite else "-",
                     _sig(r["chatter_Nm_per_step"], 2) if finite else "-"])
    return _table(["controller", "boundary layer", "ultimate ||e||", "predicted", "peak max_i abs(tau_i)/limit_i",
                   "chattering, mean ||tau_k+1 - tau_k|| N m"], rows, "studies/results/designs_tracking.json",
                  d["machine"])


def designs_cooperative() -> str:
    """Theorem 7's a-priori bound on the dual-Panda beam per per-arm torque error (docs/lemma3.md, section 5)."""
    d = _load("designs_cooperative.json")
    names = {"hold, torque error at the pose +10%": "the hold's own, `Gamma_hat - Gamma` at the pose, +10 %",
             "torque-level design, (T1) gain": "torque-level design, gain (T1) over the arm's set",
             "torque-level design, exact requirement at the pose": "torque-level design, exact requirement at the pose"}

    def torque(x: float) -> str:
        return _sig(x) if x < 1000 else f"{x:.0f}"

    rows = [[names[label], ", ".join(map(torque, b["tau_tilde_Nm"])), _length(b["position_m"]),
             f"{_sig(b['rotation_rad'])} rad"] for label, b in d["theorem7_bounds"].items()]
    return _table(["per-arm torque error used", "||tau_tilde_i|| N m", "Theorem 7: ||dp|| <=", "||dtheta|| <="], rows,
                  "studies/results/designs_cooperative.json", d["machine"])


def designs_cooperative_sim() -> str:
    """Per run of the hold study: sag, Theorem 7 a priori and with the measured h, torques, chattering and
    time in layer (docs/lemma3.md, section 6)."""
    d = _load("designs_cooperative_sim.json")
    rows = []
    for label, r in d["runs"].items():
        if "failed" in r:
            rows.append([label, "failed", "", "", "", "", "", "", ""])
            continue
        prior, measured = r["theorem7_prior"], r["theorem7_measured_h"]
        robust = any(r["robust_torque_bound_Nm"])
        rows.append([label, f"{_sig(1e3 * r['max_dp_m'])} ({_sig(1e3 * r['final_dp_m'])})",
                     _sig(1e3 * r["max_dtheta_rad"]),
                     f"{_length(prior['position_m'])}, {_sig(prior['rotation_rad'])} rad",
                     f"{_sig(1e3 * measured['position_m'])}, {_sig(measured['rotation_rad'])}",
                     f"{r['peak_tau_over_limit']:.2f}", _sig(r["max_robust_torque_Nm"]) if robust else "0",
                     _sig(r["chatter_Nm_per_step"], 2), f"{100 * r['in_layer_fraction']:.1f} %" if robust else "-"])
    return _table(["controller, layer epsilon", f"max ||dp|| mm (at {d['duration_s']:g} s)", "max ||dtheta|| mrad",
                   "Theorem 7 a priori: ||dp||, ||dtheta||", "Theorem 7, measured h: ||dp|| mm, ||dtheta|| rad",
                   "peak max abs(tau)/limit", "max ||tau_r|| N m", "chattering N m/step", "time in layer"], rows,
                  "studies/results/designs_cooperative_sim.json", d["machine"])


def designs() -> str:
    """Per arm and case of the designs study: the refined suprema, the three designs' gains and the
    exact requirement (docs/lemma3.md, Beyond Lemma 3, section 3)."""
    d = _load("designs.json")
    case = {"payload 0-3 kg, nominal": "0-3 kg, nominal", "payload 0-3 kg, nominal + 1.5 kg": "0-3 kg, nominal + 1.5 kg",
            "payload 3 kg identified": "3 kg identified"}
    rows = []
    for r in d["rows"]:
        s, g, f = r["suprema"], r["gains"], r["fraction_of_min_limit"]
        alpha, alpha_L = s["alpha"]["refined"], s["alpha_radius"]["refined"]
        book = "none" if alpha >= 1 else f"{_sig(g['book_rad_s2'], 2)} ({_sig(g['book_torque_Nm'], 2)})"
        weighted = "none" if alpha_L >= 1 else _sig(g["weighted_torque_Nm"])
        rows.append([r["arm"], case[r["case"]], _sig(alpha), f"{100 * r['alpha_fail_fraction']:.1f}%",
                     f"{alpha_L:.3f}" if alpha_L < 1 else _sig(alpha_L), f"{100 * r['sym_fail_fraction']:.1f}%",
                     _sig(s["cond"]["refined"]), _sig(s["inertia_error"]["refined"]), _sig(s["phi"]["refined"]), book,
                     weighted, _sig(g["torque_Nm"]), _sig(g["exact_torque_max_Nm"]),
                     " / ".join(["-" if weighted == "none" else _multiple(f["weighted_torque_Nm"]),
                                 _multiple(f["torque_Nm"]), _multiple(f["exact_torque_max_Nm"])])])
    return _table(["arm", "case", "alpha", "alpha >= 1", "alpha_L", "sym not PD", "cond", "Delta kg m^2", "Phi N m",
                   "book rho rad/s^2 (torque N m)", "weighted torque N m", "torque-level (T1) N m", "exact N m",
                   "x smallest limit: weighted / (T1) / exact"], rows, "studies/results/designs.json", d["machine"])


def _alpha(x: float) -> str:
    """alpha to 3 significant digits, to 5 decimals just below 1 (where 1 / (1 - alpha) matters)."""
    return f"{x:.5f}" if 0.99 <= x < 1.0 else _sig(x)


def _refined(s: dict, fmt, sign: str = ">=") -> str:
    """A refined supremum's value, ``>= value`` where its refinement did not converge (a lower bound)."""
    return fmt(s["refined"]) if s["converged"] else f"{sign} {fmt(s['refined'])}"


def _moved(s: dict, fmt, fmt_refined=None) -> str:
    """``sampled -> refined``, or one value where the two print the same."""
    sampled, refined = fmt(s["sampled"]), _refined(s, fmt_refined or fmt)
    return refined if sampled == refined else f"{sampled} -> {refined}"


def lemma3_bounds() -> str:
    """docs/lemma3.md's first table: per arm, uncertainty and Lambda_hat design the sampled and
    refined suprema and the sliding gains of ``coop-pin bounds`` (studies/lemma3_bounds.py)."""
    d = _load("lemma3_bounds.json")
    designs = {"nominal": "nominal", "payload": "nominal + 1.5 kg", "diagonal": "diagonal"}
    rows, sups = [], []
    for r in d["rows"]:
        s = r["suprema"]
        sups += s.values()
        a, aL = s["alpha"], s["alpha_radius"]
        same = abs(aL["refined"] - a["refined"]) <= 1e-6 * a["refined"] and aL["converged"] == a["converged"]
        book = r["rho_book"]
        converged = all(s[q]["converged"] for q in ("alpha", "phi", "B_M"))
        rho = ("none (alpha >= 1)" if book is None else
               (f"{book:.0f}" if book < 1000 else _sig(book, 2)) if converged else f">= {_sig(book, 3)}")
        rows.append([r["arm"], r["uncertainty"], designs[r["estimate"]], _moved(a, _alpha),
                     "= alpha" if same else _refined(aL, _sig), _moved(s["phi"], _sig, lambda x: _sig(x, 4)),
                     _refined(s["B_M"], lambda x: _sig(x, 4)),
                     _sig(r["B_m"]) if s["inertia_max"]["converged"] else f"<= {_sig(r['B_m'])}",
                     f"{100 * r['alpha_fail_fraction']:.1f}%", rho, _refined(s["phi"], lambda x: _sig(x, 4))])
    unconverged = sum(not q["converged"] for q in sups)
    note = (f"{d['n_samples']} samples a row, {d['starts']} starts, hops until {d['hops']} in a row climb no higher; "
            + ("every refined supremum converged" if not unconverged else
               f"{unconverged} of {len(sups)} refined suprema did not converge (printed as bounds)")
            + f"; {d['machine']}")
    return _table(["arm", "uncertainty", "Lambda_hat", "alpha sampled -> refined", "alpha_L",
                   "Phi sampled -> refined", "B_M", "B_m", "alpha >= 1", "rho book", "rho (3.79)"], rows,
                  "studies/results/lemma3_bounds.json", note)


def lemma3_million() -> str:
    """The 10^6-sample benchmark sweep's suprema, in a sentence under docs/lemma3.md's first table."""
    d = _load("bench_sweep.json")
    s, m = d["sweep"]["summary"], d["settings"]
    payload = "-".join(f"{p:g}" for p in m["payload"])
    n = d["sweep"]["samples"]
    count = f"10^{len(str(n)) - 1}" if str(n).strip("0") == "1" else str(n)
    return (f"The {count}-sample sweep of `benchmarks/bench_sweep.py` ({d['robot']}, links "
            f"{100 * m['link_error']:g}%, payload {payload} kg, {m['estimate']} model, refined from the "
            f"{m['n_starts']} worst samples of each quantity) gives alpha {_sig(s['alpha_sampled'])} -> "
            f"{_sig(s['alpha_refined'])}, Phi {_sig(s['phi_sampled'])} -> {_sig(s['phi_refined'], 4)} and "
            f"alpha >= 1 at {100 * s['fail_fraction']:.1f}% of the samples.\n\n"
            "From `benchmarks/results/bench_sweep.json`.\n")


def lemma3_speed() -> str:
    """README's sentence on the Lemma 3 sweep's cost on one core, from the benchmark."""
    d = _load("bench_sweep.json")
    c, s = d["chunk"], d["sweep"]
    how = "" if s["cpu_1e6_measured"] else f" (extrapolated from {s['samples']} samples)"
    return (f"A 10^6-sample sweep, refinement included, takes {s['cpu_1e6_s']:.1f} s of CPU on one core{how}; "
            f"per sample the kernel costs {c['kernel/floor']:.2f}x Pinocchio's `crba` + `rnea` of one model "
            f"(`benchmarks/bench_sweep.py` on an {d['machine']['cpu']} of {d['machine']['cores']} cores).\n")


def derivatives() -> str:
    """Values and derivatives of the Gauss dynamics against Pinocchio's constrained-dynamics derivatives,
    from Python and in C++."""
    d = _load("bench_derivatives.json")

    def us(r, key, digits=1) -> str:
        return f"{r['us'][key]:.{digits}f} us" if key in r["us"] else "not timed"

    def cpp_ratio(r) -> str:
        return f"{r['cpp kernel/pair']:.2f}x" if "cpp kernel/pair" in r else "not timed"

    rows = [[f"{r['system']} (N = {r['N']}, nv = {r['nv']})", us(r, "derivatives"),
             us(r, "constraintDynamics+derivatives"), f"{r['derivatives/pair']:.2f}x", us(r, "cpp_kernel"),
             us(r, "cpp_pair"), cpp_ratio(r), us(r, "kernel"), us(r, "python_reference", 0), us(r, "gauss"),
             us(r, "constraintDynamics")]
            for r in d["rows"]]
    return _table(["chain", "`dynamics_derivatives`", "the pair from Python", "public call / pair",
                   "bare kernel in C++", "the pair in C++", "kernel / pair (C++)", "bare kernel from Python",
                   "Python reference", "`constrained_dynamics` (gauss)", "`pin.constraintDynamics`"], rows,
                  "benchmarks/results/bench_derivatives.json", _machine(d["machine"]))


def planner_solves() -> str:
    """The planner's box-FDDP solves per scenario and horizon, and the split of one knot's work."""
    d = _load("bench_planner.json")
    rows = [[f"{r['scenario']} (N = {r['N']}, {r['nv']} joints)",
             f"{r['task']}" + ("" if r["task_scale"] == 1.0 else f" x {r['task_scale']:g}") + f", {r['T']:g} s, {r['knots']} knots",
             f"{r['iterations']}", "yes" if r["converged"] else "**no**", f"{r['solve_time']:.1f} s",
             f"{r['cpu_time']:.1f} s", f"{1e3 * r['cpu_time'] / max(r['iterations'], 1):.0f} ms", r["derivatives"],
             "within" if r.get("limit_excess", 0.0) == 0.0 else f"**{r['limit_excess']:.3g}** beyond"]
            for r in d["solves"]]
    return _table(["scenario", "task, horizon", "iterations", "converged", "solve (wall)", "solve (CPU)",
                   "per iteration (CPU)", "derivatives", "URDF limits (rad, rad/s, m, m/s, N m)"], rows,
                  "benchmarks/results/bench_planner.json",
                  _machine(d["machine"])) + _knot_note(d["per_knot"])


def _knot_note(k) -> str:
    """Where one knot's work goes, compiled knot and Python terms side by side (bench_planner's ``per_knot``)."""
    ms = lambda path, name: k[path][name]["cpu_ms"]   # noqa: E731
    note = f"\nPer knot (dual Panda, mean over a {k['knots']}-knot problem, CPU): "
    if "compiled" in k:
        note += (f"on the compiled knot (`planner_knot`) `calc` {ms('compiled', 'calc'):.3f} ms and `calcDiff` "
                 f"{ms('compiled', 'calcDiff'):.3f} ms; ")
    note += (f"on the Python terms (the reference) `calc` {ms('reference', 'calc'):.2f} ms and `calcDiff` "
             f"{ms('reference', 'calcDiff'):.2f} ms, of which the dynamics' derivatives (exact) "
             f"{k['derivatives']['cpu_ms']:.3f} ms ({k['derivatives_batch_1']['cpu_ms']:.3f} ms a knot when all "
             f"knots are one `dynamics_derivatives_batch` call); box-FDDP's backward pass "
             f"{k['backward_pass']['cpu_ms']:.3f} ms.\n")
    return note


def _converged(row) -> str:
    """A plan row's "converged" cell; with a grasp-wrench box, the component furthest past it (peak / limit)."""
    if "report" not in row:
        return ""
    text = "yes" if row["report"]["converged"] else "**no**"
    limit = row.get("grasp_wrench_limit")
    if limit is None:
        return text
    peak = row["internal"]["grasp_wrench_peak"]
    j = max(range(6), key=lambda i: peak[i] / limit[i])
    name, unit = ("f_x", "f_y", "f_z", "t_x", "t_y", "t_z")[j], "N" if j < 3 else "N m"
    kept = "kept" if peak[j] <= limit[j] * (1 + 1e-6) else "**left**"
    return f"{text}; box {kept}: {name} peak {peak[j]:.3g} / limit {limit[j]:.2g} {unit}"


def planner_lift(scenario: str) -> str:
    """The lift's plans against the thesis' closed loop: torques, internal wrench, pose error, execution."""
    d = _load(f"planner_lift_{scenario}.json")
    rows = []
    for r in d["rows"]:
        t, h, ex = r["torque"], r["internal"], r.get("executed", {})
        run = "; ".join(f"{plant}: failed ({e['failed']})" if "failed" in e else
                        f"{plant} {1e3 * e['position_error_peak']:.1f} mm, {e['internal_force_peak']:.0f} N"
                        for plant, e in ex.items()) or ""
        rows.append([r["name"], f"{t['peak_over_limit']:.2f}", f"{t['rms_total']:.1f}",
                     f"{h['force_rms']:.1f} / {h['force_peak']:.1f}", f"{h['torque_rms']:.2f} / {h['torque_peak']:.2f}",
                     f"{1e3 * r['final_position_error']:.2f} mm, {r['final_orientation_error']:.1e} rad",
                     _converged(r), run])
    header = ["plan", "peak / limit torque", "RMS torque (N m)", "internal force RMS / peak (N)",
              "internal torque RMS / peak (N m)", "final object pose error", "converged",
              "executed at 1 kHz: peak position error, peak internal force"]
    scale = d.get("lift_scale", 1.0)
    lift = "" if scale == 1.0 else f"; the lift scaled by {scale:g} (rise and rotation)"
    return _table(header, rows, f"studies/results/planner_lift_{scenario}.json", f"knots of {d['dt']:g} s{lift}")


def planner_grasp_box() -> str:
    """The fast lift's grasp-wrench box on f_z: the thesis' loop against plans, RK4 and Euler knots."""
    d = _load("planner_grasp_box_dual_panda_beam.json")
    j, box = d["component"], d["box"][d["component"]]
    rows = []
    for r in d["rows"]:
        t = f"{r['torque']['peak_over_limit']:.2f}"
        if "report" not in r:
            peak = r["grasp_wrench_peak"][j]
            rows.append([r["name"], "", f"{peak:.2f} (1 kHz)", f"{peak - box:.2f}", "", "", "", t])
            continue
        rep, ex = r["report"], r["executed"]
        rows.append([r["name"], r["integrator"], f"{r['knots_grasp_wrench_peak'][j]:.2f}", f"{rep['box_excess']:.3f}",
                     f"{1e3 * r['closure_drift']:.2f} mm",
                     f"{'yes' if rep['converged'] else '**no**'}, {rep['iterations']}, {rep['solve_time']:.1f} s",
                     f"{ex['grasp_wrench_peak'][j]:.2f} N, {1e3 * ex['position_error_peak']:.2f} mm", t])
    header = ["plan", "knots", "peak f_z (N)", "over the box (N)", "closure drift at the knots",
              "converged, iterations, solve", "executed at 1 kHz: peak f_z, object error", "peak / limit torque"]
    return _table(header, rows, f"studies/results/planner_grasp_box_{d['scenario']}.json",
                  f"the lift in {d['T']:g} s, knots of {d['dt']:g} s; box f_z <= {box:.2f} N "
                  f"({100 * d['share']:g} % of the thesis loop's peak; the static share m g / 2 is {d['static_share']:.2f} N)")


TABLES = {"agreement-states": agreement_states, "agreement-runs": agreement_runs,
          "dynamics-timings": dynamics_timings, "object-level": object_level, "closed-loop": closed_loop,
          "closed-loop-profile": closed_loop_profile,
          "openblas": openblas, "mujoco": mujoco_side_by_side,
          "mujoco-welds-held": mujoco_welds_held, "mujoco-welds-executed": mujoco_welds_executed,
          "compiled": compiled_core, "derivatives": derivatives, "lemma3-sweep": lemma3_sweep,
          "lemma3-bounds": lemma3_bounds, "lemma3-million": lemma3_million, "lemma3-speed": lemma3_speed,
          "lift-campaign": lift_campaign, "lift-stiffness": lift_stiffness,
          "ident-campaign": ident_campaign, "campaign-scaling": campaign_scaling,
          "adaptive-observer": adaptive_observer, "theorem7-credited": theorem7_credited, "designs": designs,
          "proof-step": lemma3_proof_step, "designs-tracking": designs_tracking,
          "designs-cooperative": designs_cooperative, "designs-cooperative-sim": designs_cooperative_sim,
          "planner-solves": planner_solves, "planner-lift": lambda: planner_lift("dual_panda_beam"),
          "planner-lift-panda-ur5": lambda: planner_lift("panda_ur5_beam"),
          "planner-lift-tri-hetero": lambda: planner_lift("tri_hetero_plate"),
          "planner-grasp-box": planner_grasp_box}


def render(text: str, tables: dict[str, str]) -> str:
    """``text`` with every marked table replaced by its generated version (unknown names left alone)."""
    return BLOCK.sub(lambda m: m.group(1) + tables.get(m.group("name"), m.group("body")) + m.group(4), text)


def generated() -> dict[str, str]:
    """Every table, freshly formatted from the JSON files."""
    return {name: make() for name, make in TABLES.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Write the benchmark tables into README.md and docs/*.md.")
    parser.add_argument("--check", action="store_true", help="only report documents whose tables are stale")
    args = parser.parse_args(argv)
    tables, stale = generated(), []
    for doc in DOCUMENTS:
        text = doc.read_text(encoding="utf-8")
        new = render(text, tables)
        if new != text:
            stale.append(doc.relative_to(ROOT).as_posix())
            if not args.check:
                tmp = doc.with_suffix(doc.suffix + ".tmp")
                tmp.write_text(new, encoding="utf-8")
                os.replace(tmp, doc)
    verb = "stale" if args.check else "rewritten"
    print(f"{verb}: {', '.join(stale) or 'none'}")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
