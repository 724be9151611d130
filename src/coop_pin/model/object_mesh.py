"""A held part given as a closed triangle mesh (STL, OBJ): its mass properties and where its frame sits.

The mesh is read by trimesh (vertices merged, so an STL's per-triangle vertices form one surface)
and must bound a volume: every edge shared by exactly two faces, faces wound consistently, the
normals pointing out. Its mass, COM and inertia are those of the solid of uniform density the
surface encloses (trimesh's volume integrals over the triangles). Chapter 4 puts the object
frame {o} at the COM along the principal axes, so the inertia in {o} is diagonal; the mesh's own
frame {m} (the CAD frame its vertices are given in) is placed relative to {o} by ``oMm``.

Principal axes are chosen as close to the mesh axes as the inertia allows: when the inertia at the
COM is already diagonal in mesh axes (a box or a cylinder modelled along its axes), {o} keeps the
mesh axes; otherwise each principal axis is paired with the mesh axis it is most aligned with,
pointing the same way.
"""

from __future__ import annotations

import hashlib
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from coop_pin.model import checks as check
from coop_pin.model.errors import InputError, MeshError

DIAGONAL_TOL = 1e-9   # off-diagonal inertia / trace below which the mesh axes are principal
FLAT_TOL = 1e-9       # enclosed volume / (largest extent)^3 below which a closed mesh is flat


@dataclass(frozen=True)
class ObjectMesh:
    """A mesh to draw the object with, in the mesh frame {m}.

    Attributes
    ----------
    path : pathlib.Path
        The file it was read from.
    vertices : ndarray, shape (n, 3)
        In {m}, m (the file's numbers times the scenario's ``scale``).
    faces : ndarray of int, shape (k, 3)
        Vertex indices of each triangle, counter-clockwise seen from outside.
    oMm : pinocchio.SE3
        The mesh frame in the object frame (COM, principal axes).
    sha256 : str
        The file's SHA-256 (hex), which trajectory files record.
    """

    path: Path
    vertices: np.ndarray
    faces: np.ndarray
    oMm: pin.SE3
    sha256: str

    def vertices_in_object(self) -> np.ndarray:
        """The vertices in {o}, shape (n, 3), m."""
        return self.vertices @ self.oMm.rotation.T + self.oMm.translation

    def half_extents(self) -> np.ndarray:
        """Half-sizes of the smallest box centred at the COM, along {o}, that holds the mesh, shape (3,), m."""
        return np.abs(self.vertices_in_object()).max(axis=0)


@dataclass(frozen=True)
class MeshBody:
    """The rigid body a closed mesh bounds, at uniform density.

    Attributes
    ----------
    mass : float
        kg.
    inertia : ndarray, shape (3, 3)
        About the COM in {o} (diagonal: principal moments), kg m^2.
    volume : float
        m^3.
    mesh : ObjectMesh
        The surface, in {m}, and ``oMm``.
    """

    mass: float
    inertia: np.ndarray
    volume: float
    mesh: ObjectMesh


def mesh_body(path, mass: float | None = None, density: float | None = None, scale: float = 1.0) -> MeshBody:
    """The solid bounded by the mesh at ``path``, with its frame at the COM on principal axes.

    Parameters
    ----------
    path : str or Path
        An STL or OBJ file (any format trimesh reads).
    mass, density : float
        Exactly one: the body's mass, kg, or its uniform density, kg/m^3.
    scale : float
        Metres per mesh unit (0.001 for a file in mm).

    Raises
    ------
    InputError
        ``name="mass"`` unless exactly one of ``mass`` and ``density`` is given; ``mass``,
        ``density`` or ``scale`` if not a finite number > 0.
    MeshError
        If the file cannot be read as a triangle mesh, or the mesh is open, inconsistently wound,
        turned inside out or flat (``reason`` says which).
    """
    if (mass is None) == (density is None):
        raise InputError("mass", (mass, density), "exactly one of mass (kg) and density (kg/m^3)")
    given = ("mass", mass, "kg") if density is None else ("density", density, "kg/m^3")
    check.positive_number(*given)
    surface = _read(Path(path), check.positive_number("scale", scale, "m per mesh unit"))
    volume = float(surface.volume)
    surface.density = mass / volume if density is None else density
    props = surface.mass_properties
    mRo, moments = principal_axes(np.asarray(props.inertia))
    oMm = pin.SE3(mRo, np.asarray(props.center_mass, float)).inverse()
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    mesh = ObjectMesh(Path(path), np.asarray(surface.vertices, float), np.asarray(surface.faces, int), oMm, digest)
    return MeshBody(float(props.mass), np.diag(moments), volume, mesh)


def principal_axes(I: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal axes of the inertia ``I`` (3, 3) (in mesh axes) closest to the mesh axes.

    Returns
    -------
    mRo : ndarray, shape (3, 3)
        Rotation whose columns are the principal axes in mesh axes (det +1).
    moments : ndarray, shape (3,)
        The principal moments, ``mRo.T @ I @ mRo`` = diag(moments), kg m^2.
    """
    I = 0.5 * (I + I.T)
    if np.abs(I - np.diag(np.diag(I))).max() <= DIAGONAL_TOL * np.trace(I):
        return np.eye(3), np.diag(I).copy()
    moments, axes = np.linalg.eigh(I)
    perm = max(itertools.permutations(range(3)), key=lambda p: sum(abs(axes[k, p[k]]) for k in range(3)))
    mRo, moments = axes[:, perm], moments[list(perm)]
    mRo = mRo * np.sign(np.diag(mRo) + (np.diag(mRo) == 0))
    if np.linalg.det(mRo) < 0:
        k = int(np.argmin(np.abs(np.diag(mRo))))
        mRo[:, k] *= -1
    return mRo, moments


def _read(path: Path, scale: float):
    """The mesh at ``path`` scaled to metres, refused unless it bounds a volume."""
    import trimesh  # the scenario reader imports this module; trimesh loads only for a mesh
    try:
        surface = trimesh.load(path, force="mesh")
    except Exception as e:   # trimesh raises many types for unreadable files
        raise MeshError(path, "unreadable", f"trimesh cannot read it as a triangle mesh ({e})") from None
    if not isinstance(surface, trimesh.Trimesh) or len(surface.faces) == 0:
        raise MeshError(path, "unreadable", "it holds no triangles")
    surface.apply_scale(scale)
    _check_volume(path, surface)
    return surface


def _check_volume(path: Path, surface) -> None:
    """Refuse a surface that does not bound a solid: open, inconsistently wound, inside out, flat."""
    edges = surface.edges_sorted
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if np.any(counts != 2):
        raise MeshError(path, "open", f"not closed: {int(np.sum(counts == 1))} edges border one face and "
                        f"{int(np.sum(counts > 2))} more than two (every edge must join exactly two faces)")
    if not surface.is_winding_consistent:
        raise MeshError(path, "winding", "its faces are not wound consistently (neighbours' normals disagree)")
    extent = float(np.max(surface.extents))
    with np.errstate(divide="ignore", invalid="ignore"):   # trimesh divides by the volume for the COM
        volume = float(surface.volume)
    if abs(volume) <= FLAT_TOL * extent ** 3:
        raise MeshError(path, "flat", f"it encloses no volume ({volume:.3e} m^3 within a {extent:.3g} m extent)")
    if volume < 0:
        raise MeshError(path, "inside_out", f"its normals point inward (signed volume {volume:.3e} m^3)")
