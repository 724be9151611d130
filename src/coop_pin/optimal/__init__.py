"""Optimal motions of the closed chain, planned with Crocoddyl (the optional extra ``[optimal]``).

- :mod:`.derivatives`: the dynamics (2.47) and their Jacobians, as the planner reads them;
- :mod:`.knot`: the chain's kinematics and dynamics at one knot;
- :mod:`.costs`: the cost terms (object pose and twist, torques, internal wrench (3.15),
  grasp-wrench box, closure drift, joint limits);
- :mod:`.action_model`: Crocoddyl's differential action model of the closed chain;
- :mod:`.problem`: the problem of an object task, its box-FDDP solve, the :class:`Plan`;
- :mod:`.plan_file`: the plan file (.npz).
"""

from coop_pin.optimal.action_model import ClosedChainActionModel
from coop_pin.optimal.plan_file import load_plan, save_plan
from coop_pin.optimal.problem import PRESETS, CostWeights, Plan, SolveReport, build_problem, plan_task, solve

__all__ = ["ClosedChainActionModel", "CostWeights", "PRESETS", "Plan", "SolveReport", "build_problem",
           "load_plan", "plan_task", "save_plan", "solve"]
