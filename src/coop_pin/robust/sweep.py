"""One chunk of the Lemma 3 sweep as a record of arrays, and the merge of many such records.

The sweep over millions of Sobol states runs as a campaign
(:mod:`coop_pin.experiments.campaigns`, job kind ``lemma3``): each job evaluates one chunk
with :func:`chunk_record` and stores the record in the campaign's Zarr store; at the end
:func:`merge_extremes` folds the records' top-k samples into one
:class:`~coop_pin.robust.bounds.Extremes`, which :func:`~coop_pin.robust.bounds.bounds_from_extremes`
refines. :func:`~coop_pin.robust.bounds.sweep_bounds` is the same computation in memory.
"""

from __future__ import annotations

import numpy as np

from coop_pin.robust.bounds import QUANTITIES, Extremes, UncertainSet, sobol_points
from coop_pin.robust.uncertainty import as_estimate


def chunk_record(uset: UncertainSet, estimate, start: int, count: int, seed: int, k: int = 5) -> dict:
    """Lemma 3's terms at Sobol points ``start .. start+count-1`` (scrambling ``seed``).

    Returns
    -------
    dict of ndarray
        Per quantity of :data:`~coop_pin.robust.bounds.QUANTITIES`: its values, shape (count,),
        and ``top_<name>_x``, the unit-cube points of its ``k`` largest values, shape (<= k, dim),
        descending.
    """
    x = sobol_points(uset.dim, start, count, seed)
    terms = uset.terms(as_estimate(estimate), x)
    record = {name: getattr(terms, name) for name in QUANTITIES}
    for name in QUANTITIES:
        record[f"top_{name}_x"] = x[np.argsort(record[name])[::-1][:k]]
    return record


def merge_extremes(records, k: int = 5) -> Extremes:
    """Top-``k`` samples and the failure counts (alpha >= 1, (3.75); ``sym_deficit >= 0``) over chunk records.

    ``records`` is an iterable of :func:`chunk_record` dicts; NaN values (padding of a short
    last chunk in a store) are not samples and are dropped.
    """
    ext = Extremes(k)
    for rec in records:
        valid = ~np.isnan(rec["alpha"])
        ext.n += int(np.count_nonzero(valid))
        ext.n_fail += int(np.count_nonzero(rec["alpha"][valid] >= 1.0))
        ext.n_sym_fail += int(np.count_nonzero(rec["sym_deficit"][valid] >= 0.0))
        for name in QUANTITIES:
            vals = np.sort(rec[name][valid])[::-1][:k]
            pts = rec[f"top_{name}_x"][: len(vals)]
            vals = np.concatenate([ext.values.get(name, []), vals])
            pts = np.concatenate([ext.points.get(name, np.empty((0, pts.shape[1]))), pts])
            top = np.argsort(vals)[::-1][:k]
            ext.values[name], ext.points[name] = vals[top], pts[top]
    return ext
