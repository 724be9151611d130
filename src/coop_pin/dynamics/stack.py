"""All arms of a system in one Pinocchio model (world frame), for one-call-per-algorithm evaluation.

Every arm's model, already rooted in the world at its base (:class:`~coop_pin.model.arm.Arm`),
is appended at the world origin with names prefixed ``arm{i}/`` (``appendModel`` refuses
duplicates) and the model's gravity is the world vector, so Pinocchio's world frame is this
project's world frame and no per-arm base rotation is needed. The joint-space
inertia of the stack is block-diagonal, one block per arm.

A cached :class:`ArmStack` holds no state shared between calls: its model and constants are
read-only after construction and its ``pinocchio.Data`` (the scratch every evaluation writes)
is per thread, so systems evaluated alternately or from several threads do not interfere.
"""

from __future__ import annotations

import threading
import weakref

import numpy as np
import pinocchio as pin

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def prefixed(model: pin.Model, prefix: str) -> pin.Model:
    """Copy of ``model`` with every joint and frame name (but the universe) prefixed."""
    m = pin.Model(model)
    for j in range(1, m.njoints):
        m.names[j] = prefix + m.names[j]
    for f in range(len(m.frames)):
        if m.frames[f].name != "universe":
            m.frames[f].name = prefix + m.frames[f].name
    return m


def append_arms(system) -> pin.Model:
    """One model holding every arm of ``system`` (each already rooted at its base), gravity in world axes."""
    model = pin.Model()
    for i, arm in enumerate(system.arms):
        model = pin.appendModel(model, prefixed(arm.model, f"arm{i}/"), 0, pin.SE3.Identity())
    model.gravity = pin.Motion(np.asarray(system.gravity, float), np.zeros(3))
    return model


class ArmStack:
    """Stacked evaluation of the arms' section-2.1 terms, world axes at each EE origin.

    Attributes
    ----------
    model : pinocchio.Model    the arms only; read-only after construction
    data : pinocchio.Data      the calling thread's scratch for ``model`` (:attr:`data`)
    slices : list of slice     each arm's block of q and v (revolute arms: nq = nv)
    ee_frames : list of int    EE frame ids in ``model``
    object_frame : int         frame at the object COM rigidly attached to EE 1 (``oMee_1^-1``)
    n : int                    largest nv (stacked arrays are padded to it)
    """

    def __init__(self, system):
        self.model = append_arms(system)
        offsets = np.concatenate([[0], np.cumsum([a.nv for a in system.arms])])
        self.slices = [slice(a, b) for a, b in zip(offsets[:-1], offsets[1:])]
        self.ee_frames = [self.model.getFrameId(f"arm{i}/{a.ee_frame}") for i, a in enumerate(system.arms)]
        self.ee1Mo = system.grasps[0].inverse()                                  # oMee_1^-1
        ee1 = self.model.frames[self.ee_frames[0]]                               # the object as carried by arm 1
        self.object_frame = self.model.addFrame(pin.Frame("object_by_arm0", ee1.parentJoint, self.ee_frames[0],
                                                          ee1.placement * self.ee1Mo, pin.FrameType.OP_FRAME))
        self._scratch = threading.local()
        self.kernels = threading.local()    # .kernel: this thread's compiled kernel (dynamics.compiled.kernel_for)
        self.nv = [a.nv for a in system.arms]
        self._frame_items = [(i, f, s, k)
                             for i, (f, s, k) in enumerate(zip(self.ee_frames, self.slices, self.nv))]
        self.n = max(self.nv)
        self.N = len(self.nv)
        self.uniform = len(set(self.nv)) == 1
        self.grasp_points = np.array([g.translation for g in system.grasps])      # ^o r_i, (N, 3)
        self.singular_tol = np.array([a.singular_tol for a in system.arms])
        self.singular_shift = self.singular_tol[:, None, None] ** 2 * np.eye(6)  # tol_i^2 I, (N, 6, 6)
        self.object_inertia = np.zeros((6, 6))                        # callers copy it and set the rotational block
        self.object_inertia[:3, :3] = system.object.mass * np.eye(3)
        self.object_weight = np.concatenate([system.object.mass * np.asarray(system.gravity, float), np.zeros(3)])
        self.singular_tol2 = (self.singular_tol ** 2).tolist()                    # for the trace bound
        self.eye6_flat, self.eye_n_flat = np.eye(6).ravel(), np.eye(self.n).ravel()
        self._upper = np.triu(np.ones((self.n, self.n)))
        self._strict = np.triu(np.ones((self.n, self.n)), 1)
        nv, n, i = offsets[-1], self.n, np.arange(self.N)[:, None, None]
        a, b = np.arange(n)[None, :, None], np.arange(n)[None, None, :]
        self._block_index = (i * n + a) * nv + i * n + b                          # flat index of block i's (a, b)
        for constant in (self.grasp_points, self.singular_tol, self.singular_shift, self.object_inertia,
                         self.object_weight, self.eye6_flat, self.eye_n_flat, self._upper, self._strict):
            constant.setflags(write=False)                                        # nothing shared is written

    @property
    def data(self) -> pin.Data:
        """This thread's ``pinocchio.Data`` of :attr:`model`, created on first use: the scratch of
        the evaluations (:meth:`task_space`, :meth:`joint_space`) that :meth:`ee_placement` and
        :meth:`object_placement_and_twist` read back."""
        scratch = self._scratch
        try:
            return scratch.data
        except AttributeError:
            scratch.data = self.model.createData()
            return scratch.data

    def _frames(self, data: pin.Data, with_acc: bool):
        model = self.model
        pin.updateFramePlacements(model, data)
        J = np.empty((self.N, 6, self.n)) if self.uniform else np.zeros((self.N, 6, self.n))
        acc = np.empty((self.N, 6))
        jacobian, acceleration = pin.getFrameJacobian, pin.getFrameClassicalAcceleration
        for i, f, s, k in self._frame_items:                   # per-arm Python work kept minimal
            J[i, :, :k] = jacobian(model, data, f, LWA)[:, s]
            if with_acc:
                acc[i] = acceleration(model, data, f, LWA).vector
        return J, acc

    def _blocks(self, A: np.ndarray, fill_identity: bool, upper_only: bool) -> np.ndarray:
        """Diagonal blocks (N, n, n) of a block-diagonal (nv, nv) matrix; ``upper_only``: only
        its upper triangle is valid (crba), symmetrize."""
        n, N = self.n, self.N
        if self.uniform:
            out = A.take(self._block_index)
        else:
            out = np.tile(np.eye(n), (N, 1, 1)) if fill_identity else np.zeros((N, n, n))
            for i, s in enumerate(self.slices):
                out[i, :s.stop - s.start, :s.stop - s.start] = A[s, s]
        if upper_only:
            out = out * self._upper + np.swapaxes(out * self._strict, 1, 2)
        return out

    def task_space(self, Q, V, T):
        """Terms of the task-space (Gauss) path at stacked ``(Q, V)`` and torques ``T``.

        Returns
        -------
        J : ndarray, shape (N, 6, n)       EE Jacobians (2.3)
        Lambda_inv : ndarray, shape (N, n, n)   joint-space inverse inertias (zero padding)
        ddq_free : ndarray, shape (N, n)   ``Lambda^-1 (tau - Gamma)`` by ABA
        a_free : ndarray, shape (N, 6)     free EE accelerations ``J ddq_free + Jdot v``, classical
        """
        model, data = self.model, self.data
        ddq = pin.aba(model, data, Q, V, T, pin.Convention.WORLD).copy()
        pin.computeMinverse(model, data)        # from ABA's WORLD-convention pass; also fills data.J
        pin.forwardKinematics(model, data, Q, V, ddq)
        J, a_free = self._frames(data, True)
        return J, self._blocks(data.Minv, False, False), self._pad(ddq, copy=False), a_free

    def joint_space(self, Q, V):
        """Terms of the joint-space (KKT) path: J (N,6,n), bias Jdot v (N,6), Lambda (N,n,n), Gamma (N,n)."""
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, Q, V)
        M, nle = self._blocks(data.M, True, True), self._pad(data.nle)
        pin.forwardKinematics(model, data, Q, V, np.zeros(model.nv))
        J, bias = self._frames(data, True)
        return J, bias, M, nle

    def jacobians(self) -> np.ndarray:
        """EE Jacobians (N, 6, n) after ``computeJointJacobians`` on :attr:`data`."""
        return self._frames(self.data, False)[0]

    def ee_placement(self, i: int) -> pin.SE3:
        """``wMee_i`` from the last evaluation."""
        return self.data.oMf[self.ee_frames[i]]

    def object_placement_and_twist(self):
        """``wMo = wMee_1 oMee_1^-1`` and the object twist ``[p_dot_o; w_o]`` at its COM (world
        axes, (6,)) from the last evaluation: the object follows arm 1 (frame :attr:`object_frame`)."""
        data = self.data
        return data.oMf[self.object_frame], pin.getFrameVelocity(self.model, data, self.object_frame, LWA).vector

    def _pad(self, x: np.ndarray, copy: bool = True) -> np.ndarray:
        """(sum nv,) -> (N, n), zero padding; ``copy=False`` may return a view of ``x``."""
        if self.uniform:
            x = x.reshape(self.N, self.n)
            return x.copy() if copy else x
        out = np.zeros((self.N, self.n))
        for i, s in enumerate(self.slices):
            out[i, :s.stop - s.start] = x[s]
        return out


def signature(system) -> list:
    """Cheap identity of what the cached models depend on: the arm and grasp objects, the object,
    its mass and inertia array, and the gravity array. Replacing any of them
    (``system.grasps[1] = ...``, ``system.object.mass = ...``) triggers a rebuild; editing their
    arrays in place does not. Compared with ``==``: arms by identity, grasps by identity or equal
    value (an equal SE3 gives the same models), the rest by ``id`` (:class:`SystemCache` keeps
    those objects alive, so an id is not reused while its entry lives)."""
    obj = system.object
    return [*system.arms, *system.grasps, id(obj), obj.mass, id(obj.inertia), id(system.gravity)]


class SystemCache:
    """Values built per system and rebuilt when its :func:`signature` changes.

    Keyed by ``id(system)`` with a weak reference that checks the identity and drops the entry
    when the system is collected: a lookup costs an ``id``, a dict lookup and one list
    comparison (a ``weakref.WeakKeyDictionary`` makes a new weak reference at every lookup).
    """

    def __init__(self):
        self._entries: dict = {}

    def get(self, system, build):
        """The cached value of ``system``, or ``build(system)`` stored for it if there is none or
        its signature changed."""
        key = id(system)
        entry = self._entries.get(key)
        sig = signature(system)
        if entry is None or entry[0]() is not system or entry[1] != sig:
            entries = self._entries

            def forget(ref, key=key):
                if entries.get(key, (None,))[0] is ref:
                    del entries[key]

            obj = system.object
            entry = entries[key] = (weakref.ref(system, forget), sig, build(system),
                                    (obj, obj.inertia, system.gravity))   # keeps the signature's ids unique
        return entry[2]


_CACHE = SystemCache()


def stack_for(system) -> ArmStack:
    """The :class:`ArmStack` of ``system``, built once and cached (rebuilt when :func:`signature` changes)."""
    return _CACHE.get(system, ArmStack)
