"""Campaigns: studies of many jobs (closed-loop runs, Lemma 3 sweep chunks) on Dask, stored in Zarr.

A spec (:mod:`.spec`, TOML, ``docs/campaigns.md``) defines the jobs; :mod:`.jobs` runs one;
:mod:`.store` keeps one chunk per job; :mod:`.engine` runs the pending ones serially, on a
local cluster or on a Dask scheduler.
"""

from coop_pin.experiments.campaigns.engine import CampaignRun, run_campaign
from coop_pin.experiments.campaigns.spec import CampaignSpec, read_spec, spec_from_doc
from coop_pin.experiments.campaigns.store import StoreStatus, read_results, store_status

__all__ = ["CampaignRun", "CampaignSpec", "StoreStatus", "read_results", "read_spec", "run_campaign",
           "spec_from_doc", "store_status"]
