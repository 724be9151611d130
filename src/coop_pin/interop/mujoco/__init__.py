"""coop_pin and MuJoCo side by side (optional extra ``pip install 'coop_pin[mujoco]'``).

- :mod:`.export`: a cooperative system as an ``MjSpec`` / MJCF model (arms from the same
  URDFs, object as a free body, one weld per grasp, contacts off), :class:`MujocoSettings`
  and the :data:`PRESETS` default, stiff and exact-diagonal;
- :mod:`.check`: MuJoCo's ``M(q)``, bias forces and EE poses against Pinocchio's, and the
  checked export :func:`export_checked` / :func:`write_mjcf`;
- :mod:`.bridge`: coop_pin state into MuJoCo, weld wrenches out, MuJoCo's rigid limit;
- :mod:`.plant`: MuJoCo as the plant of :func:`coop_pin.control.loop.run_closed_loop`.
"""

try:
    import mujoco  # noqa: F401
except ImportError as e:  # pragma: no cover - exercised only without the extra
    raise ImportError("coop_pin.interop.mujoco needs MuJoCo: pip install 'coop_pin[mujoco]'") from e

from coop_pin.interop.mujoco.bridge import RigidLimit, rigid_limit, set_state, weld_drift, weld_wrenches
from coop_pin.interop.mujoco.check import MODEL_TOL, ModelCheck, check_export, export_checked, write_mjcf
from coop_pin.interop.mujoco.export import PRESETS, MujocoExport, MujocoSettings, compile_export

__all__ = ["MODEL_TOL", "PRESETS", "ModelCheck", "MujocoExport", "MujocoSettings", "RigidLimit",
           "check_export", "compile_export", "export_checked", "rigid_limit", "set_state", "weld_drift",
           "weld_wrenches", "write_mjcf"]
