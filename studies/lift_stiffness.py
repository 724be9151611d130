"""The lift campaign's sag per kg of payload against its static prediction (docs/campaigns.md).

Run from the repository root (about 10 s: two closed-loop runs)::

    PYTHONPATH=src python studies/lift_stiffness.py --out studies/results/lift_stiffness.json
    python benchmarks/tables.py

The campaign (studies/results/lift_campaign.json) gives the median final object position error
per payload at zero grasp bias. This study predicts the same medians without running the
campaign: it runs the lift once with exact models and 1 kg (for the arms' rest configuration
and pose) and once without payload, then, for each of the campaign's zero-bias jobs (its own
link-mass error, from the spec's seeds), the rest error of
:func:`coop_pin.experiments.payload_sag.payload_sag` (the impedance in series with the joint
PD, and the models' gravity error), their medians per payload, and the line through them as
the campaign's slope is fitted. Theorem 5 alone predicts ``g / k*``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from coop_pin.control.coordination import ObjectCoordinator  # noqa: E402
from coop_pin.control.task_run import LoopSettings, run_task  # noqa: E402
from coop_pin.control.tasks import make_task  # noqa: E402
from coop_pin.experiments.campaigns import read_spec  # noqa: E402
from coop_pin.experiments.campaigns.kinds import job_params, n_jobs  # noqa: E402
from coop_pin.experiments.campaigns.spec import scenario_system  # noqa: E402
from coop_pin.experiments.payload_sag import payload_sag  # noqa: E402
from coop_pin.model.files import atomic_write  # noqa: E402
from coop_pin.model.impedance_params import ImpedanceParams  # noqa: E402
from coop_pin.model.perturbation import perturbed_arm, perturbed_object, with_object  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "campaigns" / "dual_panda_lift_robustness.toml"
CAMPAIGN = ROOT / "studies" / "results" / "lift_campaign.json"
PROBE = 1.0   # kg: the payload of the run that gives the rest configuration


def exact_run(nominal, p: dict, payload: float):
    """The campaign's lift with exact models and no noise: final configuration, pose, error (m)."""
    system = nominal if payload == 0.0 else with_object(nominal, perturbed_object(nominal.object, payload))
    task = make_task(p["task"], system.object_pose0, T=p["motion_time"])
    coordinator = ObjectCoordinator.from_system(system, task, obj=nominal.object)
    res = run_task(system, task, p["duration"], LoopSettings(rate=p["rate"], kp=p["kp"]), coordinator=coordinator,
                   record_every=100)
    q = [qi[:arm.nq] for qi, arm in zip(res.trajectory.q[-1], system.arms)]
    pose = res.trajectory.object_pose[-1]
    return q, pin.XYZQUATToSE3(pose), pose[:3] - res.object_pose_desired[-1, :3]


def predicted_medians(spec, nominal, q, wMo) -> dict[float, float]:
    """Per payload (kg), the median over the campaign's zero-bias jobs of the predicted |e_p| (m)."""
    errors: dict[float, list] = {}
    for i in range(n_jobs(spec)):
        p = job_params(spec, i)
        if p["grasp_bias_position"] != 0.0:
            continue
        models = [perturbed_arm(arm, mass_scale=1.0 + p["link_mass_error"]) for arm in nominal.arms]
        dx = payload_sag(nominal, q, wMo, p["payload_mass"], p["kp"], models=models)
        errors.setdefault(p["payload_mass"], []).append(float(np.linalg.norm(dx[:3])))
    return {m: float(np.median(e)) for m, e in sorted(errors.items())}


def study() -> dict:
    spec = read_spec(SPEC)
    p = job_params(spec, 0)
    nominal = scenario_system(p["scenario"], p["scenario_sha256"])
    q, wMo, e1 = exact_run(nominal, p, PROBE)
    _, _, e0 = exact_run(nominal, p, 0.0)
    k_star = len(nominal.arms) * ImpedanceParams().k
    measured = {r["payload_mass"]: r["position_error_final_median"]
                for r in json.loads(CAMPAIGN.read_text())["rows"] if r["grasp_bias_position"] == 0.0}
    predicted = predicted_medians(spec, nominal, q, wMo)
    masses = sorted(measured)
    slope = lambda medians: float(np.polyfit(masses, [medians[m] for m in masses], 1)[0])   # noqa: E731
    exact_sag = payload_sag(nominal, q, wMo, PROBE, p["kp"])
    return {"kp": p["kp"], "k_star": k_star, "g": float(-nominal.gravity[2]),
            "theorem5_slope": float(-nominal.gravity[2] / k_star),
            "exact_loop_slope": float(np.linalg.norm(e1 - e0) / PROBE),
            "exact_prediction_slope": float(np.linalg.norm(exact_sag[:3]) / PROBE),
            "campaign_slope": slope(measured), "predicted_slope": slope(predicted),
            "rows": [{"payload_mass": m, "campaign_median": measured[m], "predicted_median": predicted[m],
                      "theorem5": float(-nominal.gravity[2] * m / k_star)} for m in masses]}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    data = study()
    atomic_write(parser.parse_args(argv).out, lambda f: f.write((json.dumps(data, indent=1) + "\n").encode()))
    print(f"campaign {data['campaign_slope'] * 1e3:.2f} mm/kg, predicted {data['predicted_slope'] * 1e3:.2f}, "
          f"Theorem 5 {data['theorem5_slope'] * 1e3:.2f}")


if __name__ == "__main__":
    main()
