"""``coop-pin planar-adaptive``: the 4.4.5 example ((4.81)-(4.89)) with a chosen estimator."""

from __future__ import annotations

import numpy as np

from coop_pin.cli.common import finite
from coop_pin.estimation.planar import ESTIMATORS, AdaptiveCooperation
from coop_pin.estimation.planar.metrics import convergence

R_TRUE, PHI_TRUE = [[1.0, 0.0], [0.5, -0.86]], [np.pi, np.pi / 2]     # (4.81), (4.82)
R_HAT0 = [[1.0, 0.0], [0.5, -1.0]]                                      # (4.83), (4.84)
GOAL, T_SIM = np.array([2.0, 1.0, np.pi / 2]), 10.0                     # (4.87)


def register(sub) -> None:
    p = sub.add_parser("planar-adaptive", help="thesis 4.4.5: N = 3 planar adaptive grasp estimation")
    p.add_argument("--bias", type=finite, default=0.3,
                   help="phi_hat_13 - phi_13, rad (default 0.3 as in (4.84); the text of Fig. 4.10 says 0.5)")
    p.add_argument("--estimator", choices=ESTIMATORS + ("none",), default="ls",
                   help="grasp estimator; 'none': no adaptation (default ls)")
    p.add_argument("--rotation", type=finite, default=1.0,
                   help="factor on the desired rotation pi/2 in 10 s, dimensionless (default 1)")
    p.set_defaults(handler=cmd_planar_adaptive)


def cmd_planar_adaptive(args) -> int:
    sim = AdaptiveCooperation(R_TRUE, PHI_TRUE, R_HAT0, [np.pi, np.pi / 2 + args.bias],
                              np.diag([0.01, 0.01, 0.01]), 10.0, 100.0)            # (4.88), (4.89)
    goal = GOAL * [1.0, 1.0, args.rotation]
    adapt = args.estimator != "none"
    run = sim.run(goal / T_SIM, T_SIM, 0.01, adapt=adapt, estimator=args.estimator if adapt else "ls")
    c = convergence(run, goal)
    print(f"4.4.5, bias {args.bias} rad, estimator {args.estimator}, rotation x{args.rotation}")
    print("  thesis (text): r_tilde_13 -> 0 within ~1.5 s, phi_tilde_13 -> 0, forces -> 0, goal reached")
    for j in range(len(c.r_time)):
        print(f"  EE {j + 2}: |r_tilde| settles (1 cm) at {c.r_time[j]:.2f} s, final {c.r_final[j]:.4f} m; "
              f"|phi_tilde| settles (0.01 rad) at {c.phi_time[j]:.2f} s, final {c.phi_final[j]:.4f} rad")
    print(f"  forces below 0.1 N after {c.force_time:.2f} s (final max {c.force_final:.3g} N)")
    print(f"  goal miss {c.goal_miss[0]:.4f} m, {c.goal_miss[1]:+.4f} rad")
    return 0
