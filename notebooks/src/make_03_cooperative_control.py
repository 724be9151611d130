"""Writes notebooks/03_cooperative_control.ipynb (without outputs). Run from the repository root:

    python notebooks/src/make_03_cooperative_control.py
"""

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

CELLS = [
    ("md", """# 03 Cooperative force/motion control on two Pandas

Each arm runs its own controller at 1 kHz (position-based impedance: the impedance (2.11) with
the stiffness (2.16), mapped to joints by (2.17), tracked by feedback linearization (2.5) with
the PD law (2.7)); an object-level coordinator sends each arm its setpoint: inverse object
dynamics (2.25), Moore-Penrose load distribution (3.16)/(3.25), kinematic coordination (3.32)
and the internal wrench command (3.84)/(3.87). The plant is the joint-space closed chain
(Pinocchio constraint dynamics), integrated between the control instants with the torques held.

Checks below: Theorem 4 (tracking without internal wrenches), Theorem 8 (a 10 N squeeze that
leaves the motion alone), Assumption 1 (real arms against the task-space model with virtual
inertias) and a 3-D Example 8 (biased grasp length)."""),
    ("code", """import matplotlib
matplotlib.use("Agg")
%matplotlib inline
import matplotlib.pyplot as plt
import numpy as np
import pinocchio as pin

from coop_pin import load_scenario
from coop_pin.control import ImpedanceParams, ObjectCoordinator
from coop_pin.control.experiment import LoopSettings, kernel_wrenches, pose_errors, run_task, summarize
from coop_pin.control.ideal_model import IdealImpedanceModel
from coop_pin.tasks import make_task

beam = load_scenario("../robots/dual_panda_beam.toml")
R = lambda x: pin.Quaternion(np.asarray(x[3:])).toRotationMatrix()

def along_beam(system, run, h):
    \"\"\"Component of arm 2's wrench h[:, 1] along the unit vector EE 1 -> EE 2 (> 0: squeeze).\"\"\"
    e = np.array([system.arms[1].ee_pose(q[1]).translation - system.arms[0].ee_pose(q[0]).translation
                  for q in run.trajectory.q])
    return np.einsum("ti,ti->t", h[:, 1, :3], e / np.linalg.norm(e, axis=1, keepdims=True))"""),
    ("md", """## Theorem 4: lift 0.2 m while rotating 30 degrees about the beam axis in 3 s

Exact object model and grasps, K_P = 1e3. The object pose error stays at the level set by the
finite joint gains (Assumption 1) and decays after the motion; the Ker(G) part of the EE
wrenches (the internal wrench for this load distribution) stays near zero."""),
    ("code", """task = make_task("lift", beam.object_pose0)
run = run_task(beam, task, 3.5, record_every=10)
s = summarize(beam, run)
dp, da = pose_errors(run)
t = run.trajectory.t
print(f"position error peak {s.position_error_peak:.2e} m, final {s.position_error_final:.2e} m")
print(f"orientation error peak {s.orientation_error_peak:.2e} rad, final {s.orientation_error_final:.2e} rad")
print(f"peak Ker(G) wrench {s.internal_force_peak:.2e} N, {s.internal_torque_peak:.2e} N m; wall {s.wall_time:.1f} s")
fig, ax = plt.subplots(1, 2, figsize=(10, 3))
ax[0].semilogy(t, dp, label="|p_o - p_o^d| (m)"); ax[0].semilogy(t, da, label="orientation (rad)")
ax[0].axvline(task.T, ls=":", c="k"); ax[0].legend(); ax[0].set_xlabel("t (s)")
ax[1].plot(t, np.abs(kernel_wrenches(beam, run)).max(axis=(1, 2))); ax[1].set_ylabel("max |h_int| (N, N m)")
ax[1].set_xlabel("t (s)")
assert s.position_error_peak < 1e-4 and s.orientation_error_peak < 2e-4
assert s.position_error_final < 0.5 * s.position_error_peak
assert s.internal_force_peak < 0.02 and s.internal_torque_peak < 0.02"""),
    ("md", """## Theorem 8: a 10 N squeeze along the beam

z of (3.84) has a 10 N force along EE 1 -> EE 2 (object axes); the coordinator adds
``h^{int,d} = A^T z`` to the desired wrenches (3.87). Same lift compressed to 1.5 s, with and
without the squeeze."""),
    ("code", """fast = make_task("lift", beam.object_pose0, T=1.5)
z = np.zeros(6); z[1] = 10.0
plain = run_task(beam, fast, 2.0, record_every=10)
squeeze = run_task(beam, fast, 2.0, coordinator=ObjectCoordinator.from_system(beam, fast, z=z), record_every=10)
f = along_beam(beam, squeeze, kernel_wrenches(beam, squeeze) - kernel_wrenches(beam, plain))
dpose = np.abs(squeeze.trajectory.object_pose - plain.trajectory.object_pose).max()
print(f"squeeze realized: {f.min():.4f} .. {f.max():.4f} N (10 N asked); object pose change {dpose:.1e}")
plt.figure(figsize=(5, 3)); plt.plot(squeeze.trajectory.t, f); plt.ylabel("internal force along beam (N)")
plt.xlabel("t (s)")
assert np.allclose(f, 10.0, rtol=0.01) and dpose < 1e-6"""),
    ("md", """## Assumption 1 on real arms

Position-based impedance on the joint-space plant against the task-space ODE (2.46)-(2.47) with
the virtual inertias M_i (x_i = x_i* exactly). To make the wrenches differ from h^d the grasp
length is underestimated by 10 % (the setting of Example 8 below) and the 30 degree rotation
about z takes 1.5 s. The discrepancy shrinks as the joint gain K_P grows."""),
    ("code", """rot = make_task("rotate", beam.object_pose0, T=1.5)
short = [pin.SE3(g.rotation, 0.9 * g.translation) for g in beam.grasps]
ref = ObjectCoordinator.from_system(beam, rot, grasps=short)
ref.start([a.ee_pose(q) for a, q in zip(beam.arms, beam.q0)])
ideal = IdealImpedanceModel(beam, ref, ImpedanceParams()).simulate(1.5, 5e-3)
rows = []
for kp in (1e2, 1e3, 1e4):
    r = run_task(beam, rot, 1.5, LoopSettings(kp=kp), coordinator=ObjectCoordinator.from_system(beam, rot, grasps=short),
                 record_every=5, reachability=False)
    P = r.trajectory.object_pose
    rows.append((kp, np.linalg.norm(P[:, :3] - ideal.object_pose[:, :3], axis=1).max(),
                 max(np.linalg.norm(pin.log3(R(a) @ R(b).T)) for a, b in zip(P, ideal.object_pose)),
                 np.abs(r.trajectory.wrenches - ideal.wrenches)[:, :, :3].max(),
                 np.abs(r.trajectory.wrenches - ideal.wrenches)[:, :, 3:].max()))
print(f"{'K_P':>8s} {'|dp_o| m':>10s} {'|dR_o| rad':>11s} {'|df| N':>9s} {'|dt| N m':>9s}")
for row in rows:
    print(f"{row[0]:8.0e} {row[1]:10.2e} {row[2]:11.2e} {row[3]:9.3f} {row[4]:9.3f}")
col = np.array(rows)
assert np.all(np.diff(col[:, 2]) < 0) and np.all(np.diff(col[:, 3]) < 0)"""),
    ("md", """## Example 8 in 3-D: biased grasp length

The coordinator believes the grasps are 10 % closer (L_hat < L) or farther apart (L_hat > L)
than they are. Rotating the beam counter-clockwise about z, the arms' setpoints run on circles
inside (outside) the real ones: they squeeze (pull) the beam, and the beam rotates less (more)
than commanded."""),
    ("code", """fig, ax = plt.subplots(1, 2, figsize=(10, 3))
signs = {}
for scale in (0.9, 1.1):
    g = [pin.SE3(x.rotation, scale * x.translation) for x in beam.grasps]
    r = run_task(beam, rot, 2.0, coordinator=ObjectCoordinator.from_system(beam, rot, grasps=g), record_every=10,
                 reachability=False)
    ez = np.array([pin.log3(R(a) @ R(b).T)[2] for a, b in zip(r.trajectory.object_pose, r.object_pose_desired)])
    f = along_beam(beam, r, kernel_wrenches(beam, r))
    signs[scale] = (np.sign(f[-1]), np.sign(ez[-1]))
    ax[0].plot(r.trajectory.t, ez, label=f"L_hat = {scale} L"); ax[1].plot(r.trajectory.t, f, label=f"L_hat = {scale} L")
    print(f"L_hat = {scale} L: internal force {f[-1]:+.3f} N (> 0 squeeze), orientation error {ez[-1]:+.4f} rad")
ax[0].set_ylabel("orientation error about z (rad)"); ax[1].set_ylabel("internal force along beam (N)")
for a in ax:
    a.legend(); a.set_xlabel("t (s)")
assert signs[0.9] == (1.0, -1.0) and signs[1.1] == (-1.0, 1.0)"""),
]


def build() -> nbformat.NotebookNode:
    nb = new_notebook()
    nb.cells = [new_markdown_cell(src) if kind == "md" else new_code_cell(src) for kind, src in CELLS]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


if __name__ == "__main__":
    out = Path(__file__).resolve().parents[1] / "03_cooperative_control.ipynb"
    nbformat.write(build(), out)
    print(f"wrote {out}")
