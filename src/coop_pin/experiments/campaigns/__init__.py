"""Campaigns: studies of many jobs (closed-loop runs, identification pushes, Lemma 3 sweep chunks)
on Dask, stored in Zarr.

Each kind is one module holding its spec section, its job and its report
(:mod:`.closed_loop_runs`, :mod:`.identification_pushes`, :mod:`.lemma3_chunks`); the common
machinery dispatches by kind: :mod:`.kinds` (the registry, the spec file reader, a spec's jobs,
a store's report), :mod:`.spec` (the validated spec, the readers and seeds the kinds share),
:mod:`.store` (one chunk per job), :mod:`.engine` (the pending jobs serially, on a local cluster
or on a Dask scheduler), :mod:`.report` (the tables and figures every report is made of).
Format: ``docs/campaigns.md``.
"""

from coop_pin.experiments.campaigns.closed_loop_runs import grid_summary
from coop_pin.experiments.campaigns.engine import CampaignRun, run_campaign
from coop_pin.experiments.campaigns.identification_pushes import identification_summary
from coop_pin.experiments.campaigns.kinds import (
    KINDS,
    job_params,
    n_jobs,
    plot_report,
    read_spec,
    report_table,
    run_job,
    spec_from_doc,
)
from coop_pin.experiments.campaigns.lemma3_chunks import lemma3_spec, sweep_store_bounds
from coop_pin.experiments.campaigns.spec import CampaignSpec
from coop_pin.experiments.campaigns.store import DONE, FAILED, PENDING, StoreStatus, read_results, store_status

__all__ = ["CampaignRun", "CampaignSpec", "DONE", "FAILED", "KINDS", "PENDING", "StoreStatus", "grid_summary",
           "identification_summary", "job_params", "lemma3_spec", "n_jobs", "plot_report", "read_results",
           "read_spec", "report_table", "run_campaign", "run_job", "spec_from_doc", "store_status",
           "sweep_store_bounds"]
