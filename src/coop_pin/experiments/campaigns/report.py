"""Tables and plots of a campaign store: success over the grid and histograms (closed loop), the
scatter of the identified impedances per grid point (identification), the sampled suprema and
the share of failures of (3.75) (Lemma 3)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from coop_pin.robust.model_errors import TERM_NAMES

from .spec import CampaignSpec
from .store import ATTR, DONE, open_store, read_results

HISTOGRAMS = {"closed_loop": ("position_error_final", "internal_force_peak", "residual_peak"),
              "identification": ("mass", "damping", "stiffness"), "lemma3": ("alpha", "phi")}
IDENTIFIED = ("mass", "damping", "stiffness")   # reported: the translational entry (3.53)


def grid_summary(path) -> tuple[CampaignSpec, list[dict]]:
    """Per grid point of a closed-loop store: its axis values, runs done, success rate (over
    done runs), median final position error (m) and median peak internal force (N)."""
    spec = CampaignSpec.from_dict(open_store(path, mode="r").attrs[ATTR]["spec"])
    r = read_results(path)
    rows = []
    points = list(itertools.product(*spec.grid.values())) or [()]
    for g, point in enumerate(points):
        jobs = slice(g * spec.draws, (g + 1) * spec.draws)
        done = r["status"][jobs] == DONE
        success = r["results/success"][jobs][done]
        err = r["results/position_error_final"][jobs][done]
        force = r["results/internal_force_peak"][jobs][done]
        rows.append({**dict(zip(spec.grid, point)), "done": int(done.sum()), "runs": spec.draws,
                     "success_rate": float(success.mean()) if done.any() else np.nan,
                     "position_error_final_median": _median(err), "internal_force_peak_median": _median(force)})
    return spec, rows


def _median(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.median(x)) if len(x) else np.nan


def report_table(path) -> str:
    """The report of the store at ``path`` as fixed-width text."""
    spec = CampaignSpec.from_dict(open_store(path, mode="r").attrs[ATTR]["spec"])
    if spec.kind == "lemma3":
        return _lemma3_table(path)
    if spec.kind == "identification":
        return _table(spec, identification_summary(path)[1],
                      [f"{q} {s}" for q in ("m*", "d*", "k*") for s in ("median", "std")],
                      [f"{q}_{s}" for q in IDENTIFIED for s in ("median", "std")],
                      f"campaign {spec.name!r}: {spec.n_jobs} identification pushes ({spec.draws} per grid point, "
                      f"fit {spec.settings['fit']!r}; translation m* kg, d* N s/m, k* N/m)")
    spec, rows = grid_summary(path)
    head = [*spec.grid, "done", "success", "median |e_p| final, m", "median peak f_int, N"]
    width = [max(len(h), 10) for h in head]
    lines = [f"campaign {spec.name!r}: {spec.n_jobs} closed-loop runs ({spec.draws} per grid point)",
             "  ".join(f"{h:>{w}s}" for h, w in zip(head, width))]
    for row in rows:
        cells = [f"{row[k]:.4g}" for k in spec.grid] + [f"{row['done']}/{row['runs']}", f"{row['success_rate']:.1%}",
                                                        f"{row['position_error_final_median']:.3e}",
                                                        f"{row['internal_force_peak_median']:.3e}"]
        lines.append("  ".join(f"{c:>{w}s}" for c, w in zip(cells, width)))
    return "\n".join(lines)


def identification_summary(path) -> tuple[CampaignSpec, list[dict]]:
    """Per grid point of an identification store: its axis values, runs done, and the median and
    standard deviation (ddof 1, over the finite fits) of the translational m*, d*, k* (3.53)."""
    spec = CampaignSpec.from_dict(open_store(path, mode="r").attrs[ATTR]["spec"])
    r = read_results(path)
    rows = []
    for g, point in enumerate(list(itertools.product(*spec.grid.values())) or [()]):
        jobs = slice(g * spec.draws, (g + 1) * spec.draws)
        done = r["status"][jobs] == DONE
        row = {**dict(zip(spec.grid, point)), "done": int(done.sum()), "runs": spec.draws}
        for q in IDENTIFIED:
            x = _translational(r[f"results/{q}"][jobs][done])
            x = x[np.isfinite(x)]
            row[f"{q}_median"] = float(np.median(x)) if len(x) else np.nan
            row[f"{q}_std"] = float(np.std(x, ddof=1)) if len(x) > 1 else np.nan
        rows.append(row)
    return spec, rows


def _translational(x: np.ndarray) -> np.ndarray:
    """The (3.53) entry of identification results: scalars as they are, else column 0 of (n, 4)."""
    return x if x.ndim == 1 else x[:, 0]


def _table(spec: CampaignSpec, rows: list[dict], heads: list[str], keys: list[str], title: str) -> str:
    head = [*spec.grid, "done", *heads]
    width = [max(len(h), 10) for h in head]
    lines = [title, "  ".join(f"{h:>{w}s}" for h, w in zip(head, width))]
    for row in rows:
        cells = [f"{row[k]:.4g}" for k in (*spec.grid, "done", *keys)]
        cells[len(spec.grid)] = f"{row['done']}/{row['runs']}"
        lines.append("  ".join(f"{c:>{w}s}" for c, w in zip(cells, width)))
    return "\n".join(lines)


def _lemma3_table(path) -> str:
    r = read_results(path)
    done = r["status"] == DONE
    alpha = r["results/alpha"][done].ravel()
    alpha = alpha[~np.isnan(alpha)]
    lines = [f"Lemma 3 sweep: {done.sum()}/{len(done)} chunks, {len(alpha)} samples (sampled, not refined)"]
    for name in TERM_NAMES:
        x = r[f"results/{name}"][done]
        lines.append(f"  sup {name:18s} {np.nanmax(x) if x.size else np.nan:12.5g}")
    lines.append(f"  (3.75) fails (alpha >= 1) at {int((alpha >= 1).sum())} samples "
                 f"({100 * np.mean(alpha >= 1) if len(alpha) else np.nan:.2f}%)")
    return "\n".join(lines)


def plot_report(path, out_dir) -> list[Path]:
    """Write the report's PNG plots into ``out_dir`` (created); returns their paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    spec = CampaignSpec.from_dict(open_store(path, mode="r").attrs[ATTR]["spec"])
    r = read_results(path)
    done = r["status"] == DONE
    names = [f"results/{n}" for n in HISTOGRAMS[spec.kind]]
    fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 3.2))
    for ax, name in zip(np.atleast_1d(axes), names):
        x = r[name][done]
        x = _translational(x) if spec.kind == "identification" else x.ravel()
        ax.hist(x[np.isfinite(x)], bins=40)
        ax.set_xlabel(name.split("/")[1])
    paths = [_save(fig, out / "histograms.png", plt)]
    if spec.kind == "closed_loop" and spec.grid:
        paths.append(_success_plot(path, out / "success.png", plt))
    return paths


def _success_plot(path, target: Path, plt) -> Path:
    spec, rows = grid_summary(path)
    axes = list(spec.grid)
    rate = np.array([row["success_rate"] for row in rows])
    fig, ax = plt.subplots(figsize=(5, 4))
    if len(axes) == 2:
        shape = [len(v) for v in spec.grid.values()]
        im = ax.imshow(rate.reshape(shape).T, origin="lower", vmin=0, vmax=1, aspect="auto")
        ax.set_xticks(range(shape[0]), [f"{v:g}" for v in spec.grid[axes[0]]])
        ax.set_yticks(range(shape[1]), [f"{v:g}" for v in spec.grid[axes[1]]])
        ax.set_xlabel(axes[0])
        ax.set_ylabel(axes[1])
        fig.colorbar(im, label="success rate")
    else:
        ax.plot(range(len(rate)), rate, "o-")
        ax.set_xlabel("grid point (" + ", ".join(axes) + ")")
        ax.set_ylabel("success rate")
    return _save(fig, target, plt)


def _save(fig, target: Path, plt) -> Path:
    fig.tight_layout()
    fig.savefig(target, dpi=100)
    plt.close(fig)
    return target
