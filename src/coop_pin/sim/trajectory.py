"""A simulated closed-chain trajectory and its file format (.npz arrays + JSON metadata).

:meth:`Trajectory.load` is the one reader of these files: the playback and the CLI use it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from coop_pin.model.files import atomic_write

TRAJ_MISSING = "{path}: not a coop_pin trajectory: missing arrays {missing}"
TRAJ_SHAPES = "{path}: inconsistent trajectory arrays: {what}"


@dataclass
class Trajectory:
    """A simulated closed-chain trajectory, T samples.

    Attributes
    ----------
    t : ndarray, shape (T,)                 s
    q, v : ndarray, shape (T, N, n)         joint positions / velocities (rad, rad/s)
                                            n = max_i nv_i, zero-padded (:func:`pad_arms`)
    object_pose : ndarray, shape (T, 7)     wMo as xyz + quaternion (x, y, z, w), Pinocchio order
    object_twist : ndarray, shape (T, 6)    ``[p_dot_o; w_o]`` at the COM, world axes
    wrenches : ndarray, shape (T, N, 6)     h_i on EE i, world axes at the EE origin
    residual : ndarray, shape (T,)          max_i ||log6(wMee_i^-1 wMo oMee_i)|| (m and rad)
    velocity_residual : ndarray, shape (T,) max_i |J_i v_i - G_i^T x_dot_o| (m/s and rad/s)
    object_wrench : ndarray, shape (T, 6)   h_o from the object's equation (2.27)
    meta : dict                             JSON-serializable settings and summary
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    object_pose: np.ndarray
    object_twist: np.ndarray
    wrenches: np.ndarray
    residual: np.ndarray
    velocity_residual: np.ndarray
    object_wrench: np.ndarray
    meta: dict = field(default_factory=dict)

    ARRAYS = ("t", "q", "v", "object_pose", "object_twist", "wrenches", "residual", "velocity_residual",
              "object_wrench")

    def save(self, path) -> Path:
        """Write to ``path`` (.npz) atomically (:func:`coop_pin.model.files.atomic_write`), with the
        permissions the umask allows (not the owner-only ones of a temporary file)."""
        arrays = {k: getattr(self, k) for k in self.ARRAYS}
        return atomic_write(path, lambda f: np.savez(f, meta=np.array(json.dumps(self.meta)), **arrays),
                            shared=True)

    @classmethod
    def load(cls, path) -> "Trajectory":
        """Read a file written by :meth:`save`, checking names and shapes (clear error otherwise)."""
        path = Path(path)
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in cls.ARRAYS + ("meta",) if k not in z.files]
            if missing:
                raise ValueError(TRAJ_MISSING.format(path=path, missing=missing))
            arrays = {k: z[k] for k in cls.ARRAYS}
            meta = json.loads(str(z["meta"]))
        _check_shapes(path, arrays)
        return cls(meta=meta, **arrays)


def pad_arms(x) -> np.ndarray:
    """Per-arm vectors of different lengths as one zero-padded array, the layout of
    :attr:`Trajectory.q`, ``v`` (and a closed loop's torques).

    Parameters
    ----------
    x : list of array_like, shape (n_i,)
        One vector per arm (joint positions, velocities or torques), N of them.

    Returns
    -------
    ndarray, shape (N, max_i n_i)
        Row i holds ``x[i]`` in its first n_i entries and zeros after them.
    """
    n = max(len(xi) for xi in x)
    out = np.zeros((len(x), n))
    for i, xi in enumerate(x):
        out[i, :len(xi)] = xi
    return out


def _check_shapes(path, a) -> None:
    T = a["t"].shape[0] if a["t"].ndim == 1 else -1
    expected = {"t": (T,), "residual": (T,), "velocity_residual": (T,), "object_pose": (T, 7),
                "object_twist": (T, 6), "object_wrench": (T, 6)}
    bad = [f"{k} {a[k].shape} != {s}" for k, s in expected.items() if a[k].shape != s]
    if a["q"].ndim != 3 or a["q"].shape[0] != T or a["v"].shape != a["q"].shape:
        bad.append(f"q {a['q'].shape} / v {a['v'].shape} are not (T={T}, N, n)")
    elif a["wrenches"].shape != (T, a["q"].shape[1], 6):
        bad.append(f"wrenches {a['wrenches'].shape} != (T, N, 6)")
    if bad:
        raise ValueError(TRAJ_SHAPES.format(path=path, what="; ".join(bad)))
