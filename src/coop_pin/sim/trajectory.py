"""A simulated closed-chain trajectory and its file format (.npz arrays + JSON metadata).

:meth:`Trajectory.load` is the one reader of these files: the playback and the CLI use it.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from coop_pin.model.errors import FileFormatError, InputError
from coop_pin.model.files import atomic_write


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
    def load(cls, path) -> Trajectory:
        """Read a file written by :meth:`save`: the one reader of trajectory files.

        Raises
        ------
        FileNotFoundError
            If ``path`` does not exist.
        FileFormatError
            If it is not an ``.npz`` archive, lacks one of :attr:`ARRAYS` or ``meta`` (JSON), or
            its arrays' shapes disagree (``what`` says which).
        """
        path = Path(path)
        expected = f"a coop_pin trajectory .npz (Trajectory.save) with arrays {list(cls.ARRAYS)} and meta"
        with _open_npz(path, expected) as z:
            missing = [k for k in cls.ARRAYS + ("meta",) if k not in z.files]
            if missing:
                raise FileFormatError(path, f"missing arrays {missing}", expected)
            arrays = {k: z[k] for k in cls.ARRAYS}
            try:
                meta = json.loads(str(z["meta"]))
            except ValueError:
                raise FileFormatError(path, "meta is not a JSON string", expected) from None
        _check_shapes(path, arrays)
        return cls(meta=meta, **arrays)

    def check_system(self, system, source) -> None:
        """Refuse a ``system`` whose arms are not the ones this trajectory was recorded with.

        Compares the registry names in ``meta["robots"]`` (when recorded) with
        :func:`robot_names` of ``system``, the arm count N and padded joint count n of
        :attr:`q` with the system's, and the SHA-256 of each URDF arm's file in
        ``meta["urdfs"]`` (when recorded) with the system's ``urdfs``.

        Raises
        ------
        InputError
            ``name`` = ``source`` (the scenario's name or path), ``value`` = its robot names, or
            the URDF records of its arms when a file is not the recorded one.
        """
        names = robot_names(system)
        recorded = self.meta.get("robots")
        shape = (system.N, max(arm.nv for arm in system.arms))
        if (recorded is not None and list(recorded) != names) or self.q.shape[1:] != shape:
            raise InputError(str(source), names, f"a scenario with the trajectory's arms "
                             f"{recorded if recorded is not None else ''} (N, n) = {self.q.shape[1:]}, "
                             f"not (N, n) = {shape}")
        files = getattr(system, "urdfs", None) or [None] * system.N
        urdfs = self.meta.get("urdfs")
        if urdfs is not None and [u and u["sha256"] for u in urdfs] != [u and u["sha256"] for u in files]:
            raise InputError(str(source), files, f"the URDF files the trajectory was recorded with: {urdfs}")


def robot_names(system) -> list[str]:
    """The registry name of each arm: ``system.robots`` for a scenario's system, else the arms' names."""
    return list(getattr(system, "robots", None) or [arm.name for arm in system.arms])


def scenario_meta(system) -> dict:
    """What a trajectory file records of its system so that it plays back anywhere.

    Returns
    -------
    dict
        ``system`` (its name), ``robots`` (:func:`robot_names`) and, for a system read from a
        scenario, ``scenario`` (where it was read), ``scenario_text`` (the whole TOML text),
        ``scenario_folder`` (the absolute folder a relative ``object.mesh`` is read from) and,
        when an arm comes from a URDF file, ``urdfs`` (per arm None or ``{"path": as the scenario
        writes it, "sha256": hex digest}``, so playback finds the file and refuses a changed one);
        for a part given by a mesh, ``object_mesh_sha256`` (the same for the mesh file).
    """
    meta = {"system": system.name, "robots": robot_names(system)}
    if getattr(system, "scenario_text", None) is not None:
        meta.update(scenario=system.scenario_source, scenario_text=system.scenario_text,
                    scenario_folder=system.scenario_folder)
    if any(getattr(system, "urdfs", None) or ()):
        meta["urdfs"] = list(system.urdfs)
    if getattr(system.object, "mesh", None) is not None:
        meta["object_mesh_sha256"] = system.object.mesh.sha256
    return meta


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


def _open_npz(path: Path, expected: str):
    """``np.load(path)`` as an ``NpzFile``; :class:`FileFormatError` for anything else."""
    try:
        z = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        raise FileFormatError(path, "not an .npz archive", expected) from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise FileFormatError(path, "a single .npy array, not an .npz archive", expected)
    return z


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
        raise FileFormatError(path, "inconsistent trajectory arrays: " + "; ".join(bad),
                              "t, residual, velocity_residual (T,); object_pose (T, 7); object_twist and "
                              "object_wrench (T, 6); q and v (T, N, n); wrenches (T, N, 6)")
