"""``coop-pin campaign run|status|report``: studies of many jobs on Dask, stored in Zarr.

``run SPEC.toml --out STORE.zarr`` runs the pending jobs of a spec (``docs/campaigns.md``) on
an embedded local cluster (``--workers N``, default one per core; 0 runs them in this
process) or on ``--scheduler tcp://HOST:PORT``, and resumes when the store exists. ``status``
counts done, failed and pending jobs; ``report`` prints a table and can write plots.
"""

from __future__ import annotations

from coop_pin.experiments.campaigns import plot_report, read_spec, report_table, run_campaign, store_status


def register(sub) -> None:
    p = sub.add_parser("campaign", help="run a study of many jobs (Dask), its status and report (Zarr store)")
    cmds = p.add_subparsers(dest="campaign_command", required=True, metavar="ACTION", help="run, status or report")
    run = cmds.add_parser("run", help="run (or resume) a campaign spec into a store")
    run.add_argument("spec", help="campaign spec TOML file (docs/campaigns.md)")
    run.add_argument("--out", required=True, help="Zarr store directory (created, or resumed)")
    run.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core; "
                     "0: in this process)")
    run.add_argument("--scheduler", help="address of a running Dask scheduler, tcp://HOST:PORT")
    run.add_argument("--retry-failed", action="store_true", help="run the jobs recorded as failed again")
    run.set_defaults(handler=cmd_run, saved=_saved)
    status = cmds.add_parser("status", help="done, failed and pending jobs of a store")
    status.add_argument("store")
    status.set_defaults(handler=cmd_status)
    report = cmds.add_parser("report", help="table of a store's results; --plots DIR writes figures")
    report.add_argument("store")
    report.add_argument("--plots", help="folder for PNG figures (histograms; closed loop: success over the grid)")
    report.set_defaults(handler=cmd_report)


def _saved(args) -> str:
    return f"the finished jobs are saved in {args.out}: run the same command again to resume"


def cmd_run(args) -> int:
    spec = read_spec(args.spec)
    r = run_campaign(spec, args.out, workers=args.workers, scheduler=args.scheduler, retry_failed=args.retry_failed)
    print(f"campaign {spec.name!r}: {len(r.computed)} jobs run ({len(r.failed)} failed), {r.skipped} already "
          f"complete, in {r.seconds:.1f} s; store {r.store}")
    return _print_status(args.out)


def cmd_status(args) -> int:
    return _print_status(args.store)


def _print_status(store) -> int:
    s = store_status(store)
    print(f"{store}: campaign {s.name!r} ({s.kind}, coop_pin {s.version}): {s.done}/{s.n_jobs} done, "
          f"{s.failed} failed, {s.pending} pending")
    for index, note in s.failures[:10]:
        print(f"  job {index} failed: {note.splitlines()[0] if note else '?'}")
    if len(s.failures) > 10:
        print(f"  ... and {len(s.failures) - 10} more")
    return 0


def cmd_report(args) -> int:
    print(report_table(args.store))
    if args.plots:
        for path in plot_report(args.store, args.plots):
            print(f"  plot written to {path}")
    return 0
