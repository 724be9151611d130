"""The report of a closed-loop or identification campaign store as a results JSON (the tables
of docs/campaigns.md).

    PYTHONPATH=src python studies/campaign_results.py /tmp/lift.zarr --out studies/results/lift_campaign.json
    PYTHONPATH=src python studies/campaign_results.py /tmp/ident.zarr --out studies/results/ident_campaign.json
    python benchmarks/tables.py        # renders them into docs/campaigns.md

Per grid point the rows of :func:`coop_pin.experiments.campaigns.grid_summary` (runs
done, success rate, median final object position error in m and peak internal force in N) or
of :func:`~coop_pin.experiments.campaigns.identification_summary` (median and standard
deviation of the translational m*, d*, k*); and the store's totals (jobs done, failed, runs
that ended in a physical error, CPU seconds of the jobs).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from collections import Counter
from pathlib import Path

import numpy as np

from coop_pin.experiments.campaigns import DONE, grid_summary, identification_summary, read_results, store_status
from coop_pin.model.files import atomic_write


def results(store) -> dict:
    """The JSON-ready report of the closed-loop or identification campaign ``store``."""
    kind = store_status(store).kind
    spec, rows = (identification_summary if kind == "identification" else grid_summary)(store)
    s = store_status(store)
    r = read_results(store)
    done = r["status"] == DONE
    physical = Counter(note.split(":", 1)[0] for note in r["note"][done] if note)
    clean = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in row.items()} for row in rows]
    return {"campaign": spec.name, "kind": kind, "coop_pin": s.version, "n_jobs": s.n_jobs, "done": s.done, "failed": s.failed,
            "pending": s.pending, "draws": spec.draws, "grid": spec.grid, "random": {k: list(v) for k, v in
                                                                                     spec.random.items()},
            "settings": {k: v for k, v in spec.settings.items() if k not in ("scenario", "scenario_sha256")},
            "unsuccessful_by_error": dict(physical),
            "job_cpu_seconds_total": float(np.nansum(r["seconds"][done])),
            "job_seconds_median": float(np.median(r["seconds"][done])) if done.any() else None,
            "machine": f"{platform.machine()}, {os.cpu_count()} cores (shared), load average "
                       f"{os.getloadavg()[0]:.2f} when reported", "rows": clean}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store")
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args(argv)
    data = results(args.store)
    atomic_write(args.out, lambda f: f.write((json.dumps(data, indent=1) + "\n").encode()))
    print(f"{args.out}: {data['done']}/{data['n_jobs']} runs done")


if __name__ == "__main__":
    main()
