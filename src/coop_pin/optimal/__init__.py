"""Optimal motions of the closed chain, planned with Crocoddyl (the optional extra ``[optimal]``).

- :mod:`.weights`: the cost weights and the presets (importable without Crocoddyl);
- :mod:`.derivatives`: the dynamics (2.47) and their Jacobians, as the planner reads them;
- :mod:`.knot`: the chain's kinematics and dynamics at one knot;
- :mod:`.costs`: the cost terms (object pose and twist, torques, internal wrench (3.15),
  grasp-wrench box, closure drift, joint limits, regularization);
- :mod:`.action_model`: Crocoddyl's differential action model of the closed chain;
- :mod:`.standing`: the standing start, torques that hold the chain still within the limits;
- :mod:`.problem`: the problem of an object task, its box-FDDP solve, the :class:`Plan`;
- :mod:`.plan_file`: the plan file (.npz); :mod:`.execution`: a plan in the closed loop.

The names below other than the weights import Crocoddyl when first used; without it they raise
the ``ImportError`` of :func:`require_crocoddyl`, which names the install command.
"""

import importlib

from coop_pin.optimal.weights import PRESETS, WEIGHT_NAMES, CostWeights

_LAZY = {"ClosedChainActionModel": "action_model", "Plan": "problem", "SolveReport": "problem",
         "build_problem": "problem", "plan_task": "problem", "solve": "problem", "load_plan": "plan_file",
         "save_plan": "plan_file", "plan_trajectory": "plan_file", "run_plan": "execution"}

__all__ = ["CostWeights", "INSTALL", "PRESETS", "WEIGHT_NAMES", "require_crocoddyl", *_LAZY]

#: how to install the planner's extra (README's install command: the binding without its pins)
INSTALL = 'pip install "coop_pin[optimal]" && pip install --no-deps crocoddyl==3.2.1'


def require_crocoddyl() -> None:
    """Import Crocoddyl, the planner's solver.

    Raises
    ------
    ImportError
        If it is not installed, one line naming what is missing and :data:`INSTALL`.
    """
    try:
        import crocoddyl  # noqa: F401
    except ImportError as e:
        raise ImportError(f"the planner (coop_pin.optimal) needs Crocoddyl, which is not installed: {INSTALL}") from e


def __getattr__(name):
    if name in _LAZY:
        require_crocoddyl()
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
