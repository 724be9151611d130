// Exact partial derivatives of the Gauss closed-chain dynamics (2.46)-(2.47) on Pinocchio's C++ API.
//
// The Python reference is coop_pin/dynamics/derivatives.py (dynamics_derivatives); this file
// computes what it computes: the value by gaussDynamics, then dR/dx of the residuals R1 (joint
// space), R2 (EE accelerations), R3 (object) from the RNEA partials (Pinocchio's
// computeRNEADerivatives recursion, in world axes on the value pass's kinematics for an
// all-revolute chain) and the frame partials in world axes, and dy/dx = -(dR/dy)^-1 dR/dx by the
// Gauss solve of the value (its W_i, M_i, K). Columns of every partial: (dq | dv | dtau), nv each.
//
// Block-sparse: dR1_i/dx lives on arm i's own columns (q_i, v_i, tau_i), dR2_i/dx on arm i's
// (q_i, v_i) and arm 1's (q_1, v_1) (the object state comes from arm 1), dR3/dx on arm 1's
// (q_1, v_1); the solve multiplies those blocks only, and only the result (dense: every torque
// moves the object) is written over all 3 nv columns. Every matrix lives in the workspace.
#pragma once

#include <vector>

#include "coop_pin/gauss.hpp"

namespace coop_pin
{
  using Matrix3x = Eigen::Matrix<double, 3, Eigen::Dynamic>;

  /// \brief One frame's twist and classical acceleration, world axes at its origin, and their
  ///        partials over its arm's columns (the frame moves with that arm only).
  struct FramePartials
  {
    FramePartials(const pinocchio::Model & model, const ChainConstants & chain, pinocchio::FrameIndex frame, std::size_t arm);

    pinocchio::FrameIndex frame;                 ///< the frame, on joint `joint` of arm `arm`
    pinocchio::JointIndex joint;
    std::size_t arm;
    std::vector<Eigen::Index> cols;              ///< the arm's columns that support the frame (the others stay zero)
    std::vector<pinocchio::JointIndex> parents;  ///< the parent joint of each column's joint
    Vector6 vel, acc;                            ///< [v; w] and [classical a; w_dot]
    Matrix6x dvel_dq, dvel_dv, dacc_dq, dacc_dv; ///< 6 x n; dvel_dv is the frame Jacobian, world axes
    Matrix6x J_local;                            ///< the frame Jacobian, LOCAL (6 x n)
    Matrix3x J_theta;                            ///< its angular rows in world axes (3 x n)
    pinocchio::SE3 oMf;
  };

  /// \brief Scratch of one derivative evaluation for one chain; owned by the caller with its Data.
  struct DerivativesWorkspace
  {
    DerivativesWorkspace(const pinocchio::Model & model, const ChainConstants & chain);

    Eigen::MatrixXd dtau_dq, dtau_dv, dtau_da;  ///< the RNEA's partials (nv x nv, block diagonal; dtau_da: Pinocchio's path only)
    std::vector<WorldInertia> Y;                ///< revolute path: body, then composite inertias (per joint)
    std::vector<Eigen::Vector3d> dY_w;          ///< ... their variation dY [x_v; x_w] = [dY_w x x_w; dY_ww x_w]
    std::vector<Eigen::Matrix3d> dY_ww;
    Matrix6x dYtJ;                              ///< ... dY^T S_i per column (6 x nv)
    std::vector<FramePartials> frames;          ///< EE 1..N, then the object frame (on arm 1)
    std::vector<Eigen::MatrixXd> supports;      ///< arm i: A(j, k) = 1 where joint j strictly supports k and k EE i
    std::vector<Eigen::MatrixXd> r1;            ///< dR1_i/d(q_i | v_i), n_i x 2 n_i (d/dtau_i = -I)
    std::vector<Matrix6x> r2_own, r2_obj;       ///< dR2_i/d(q_i | v_i) (6 x 2 n_i), /d(q_1 | v_1) (6 x 2 n_1; arm 1: in own)
    Matrix6x r3;                                ///< dR3/d(q_1 | v_1) (6 x 2 n_1)
    Matrix3x dth, dw, dr;                       ///< object rotation, angular velocity, a grasp vector over (q_1 | v_1)
    Matrix3x t3;                                ///< S(f_i) J_p,i (3 x max n_i)
    Matrix6x de, de_rate;                       ///< closure error partials over (q_i | v_i) or (q_1 | v_1)
    Matrix6x J_rel;                             ///< relative LOCAL Jacobian of a closure (6 x max n_i)
    std::vector<Matrix6x> A;                    ///< J_i Lambda_i^-1 = B_i W_i^T (6 x n_i)
    std::vector<Eigen::MatrixXd> L;             ///< Lambda_i^-1 = W_i W_i^T (n_i x n_i)
    Matrix6x U;                                 ///< u_i = J_i Lambda_i^-1 dR1_i - dR2_i on (q_i | v_i | tau_i) (6 x 3 max n_i)
    std::vector<Matrix6x> X_own, X_obj;         ///< M_i u_i on (q_i | v_i | tau_i) and (q_1 | v_1)
    Eigen::MatrixXd D;                          ///< d(J_i^T h_i)/dq_i (max n_i square)
    RowMatrixXd rhs;                            ///< -dR3 - sum_i G_i M_i u_i, the object level's right side (6 x 3nv)
  };

  /// \brief Values and partials of one state; the partials' columns are (dq | dv | dtau), row-major
  ///        (the layout numpy gets).
  struct DerivativesResult
  {
    GaussResult values;        ///< the Gauss solve at the state (status: GaussStatus bits)
    RowMatrixXd ddq_dx;        ///< nv x 3nv
    RowMatrixXd h_dx;          ///< 6N x 3nv, rows 6i..6i+5: h_i
    RowMatrixXd a_o_dx;        ///< 6 x 3nv
  };

  ///
  /// \brief gaussDynamics at (q, v, tau) and the exact partials of ddq, h and x_dd_o w.r.t. the
  ///        stacked q, v and tau (revolute arms: nq = nv), Baumgarte terms included.
  ///
  /// Partials are written only if res.values.status has neither OBJECT_NOT_SPD nor KERNEL_FAILED.
  /// \throws std::runtime_error if a Lambda_i is not positive definite (as gaussDynamics)
  ///
  void gaussDerivatives(
    const pinocchio::Model & model,
    pinocchio::Data & data,
    const ChainConstants & chain,
    const GaussOptions & options,
    const Eigen::Ref<const Eigen::VectorXd> & q,
    const Eigen::Ref<const Eigen::VectorXd> & v,
    const Eigen::Ref<const Eigen::VectorXd> & tau,
    GaussWorkspace & ws,
    DerivativesWorkspace & dws,
    DerivativesResult & res);

  /// \brief Results of gaussDerivativesBatch, one row per state; a partial's row is its matrix in row-major order.
  struct DerivativesBatch
  {
    RowMatrixXd ddq, a_o, h;          ///< B x nv, B x 6, B x 6N
    RowMatrixXd ddq_dx, h_dx, a_o_dx; ///< B x (nv 3nv), B x (6N 3nv), B x (6 3nv)
    Eigen::VectorXi status;           ///< GaussStatus bits per row; a row with a nonzero status is left zero
  };

  ///
  /// \brief gaussDerivatives over B states (rows of Q, V, T), on `threads` threads, each with its
  ///        own Data and workspaces (detail::parallelRows: a row that throws gets KERNEL_FAILED).
  ///
  void gaussDerivativesBatch(
    const pinocchio::Model & model, const ChainConstants & chain, const GaussOptions & options, const BatchStates & states,
    DerivativesBatch & out);
} // namespace coop_pin
