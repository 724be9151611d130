"""Kinematic object-level controller in SE(2), (4.50)-(4.51).

End effector 1 carries the object frame (4.50); end effector j = 2..N gets the desired twist
of its grasp point from the estimates ``r_hat_1j`` (frame {1}) and ``phi_hat_1j``, expressed in
its own frame {j}:

    ^j xdot_j^d = ( R(phi_hat_1j)^T [ ^1 pdot_o^d + omega s(r_hat_1j) ],  omega )

(4.51) prints ``R(phi_hat_1j) [ ^1 pdot_o^d - omega s(r_hat_1j) ]``: with exact estimates
that twist is not a rigid-body motion, see docs/errata.md and
``tests/test_planar_model.py::test_printed_controller_4_51_is_not_rigid``.
"""

from __future__ import annotations

import numpy as np

from coop_pin.estimation.planar.kinematics import rot2, s_op


def desired_ee_twists(v_o_body, omega, r_hat, phi_hat) -> np.ndarray:
    """Desired twists of all end effectors, each in its own frame, (4.50)-(4.51).

    Parameters
    ----------
    v_o_body : ndarray, shape (2,)
        Desired object (= end effector 1) linear velocity in frame {1}, m/s.
    omega : float
        Desired angular velocity, rad/s.
    r_hat : ndarray, shape (N-1, 2)
        Estimated grasp vectors ``r_hat_1j`` in frame {1}, m.
    phi_hat : ndarray, shape (N-1,)
        Estimated relative orientations ``phi_hat_1j``, rad.

    Returns
    -------
    ndarray, shape (N, 3)
        ``^i xdot_i^d = [v_x, v_y, omega]`` in frame {i}.
    """
    v1 = np.asarray(v_o_body, dtype=float)
    v_j = v1 + omega * s_op(r_hat)                        # (N-1, 2), frame {1}
    v_j = np.einsum("jba,jb->ja", rot2(phi_hat), v_j)     # R^T: frame {1} -> frame {j}
    lin = np.vstack([v1, v_j])
    return np.column_stack([lin, np.full(len(lin), float(omega))])
