// Exact partial derivatives of the Gauss closed-chain dynamics (2.46)-(2.47) on Pinocchio's C++ API.
//
// The Python reference is coop_pin/dynamics/derivatives.py (dynamics_derivatives); this file
// follows it step by step: the value by gaussDynamics, then dR/dx of the residuals R1 (joint
// space), R2 (EE accelerations), R3 (object) from computeRNEADerivatives,
// computeForwardKinematicsDerivatives and the LOCAL frame derivatives (rotated to world axes),
// and dy/dx = -(dR/dy)^-1 dR/dx by the Gauss solve of the value (its W_i, M_i, K), applied to
// 3 nv right sides. Columns of every partial: (dq | dv | dtau), nv each.
#pragma once

#include <vector>

#include "coop_pin/gauss.hpp"

namespace coop_pin
{
  /// \brief Scratch of one derivative evaluation for one chain; owned by the caller with its Data.
  struct DerivativesWorkspace
  {
    DerivativesWorkspace(const pinocchio::Model & model, const ChainConstants & chain);

    Eigen::MatrixXd dtau_dq, dtau_dv, dtau_da;  ///< computeRNEADerivatives' outputs (nv x nv)
    Matrix6x vq, vv, aq, av, Jl, Jw;            ///< one frame's LOCAL partials and Jacobians (6 x nv)
    Eigen::MatrixXd r1;                         ///< dR1/dx (nv x 3nv)
    std::vector<Matrix6x> r2;                   ///< dR2_i/dx (6 x 3nv each)
    Matrix6x r3;                                ///< dR3/dx (6 x 3nv)
    std::vector<Eigen::MatrixXd> supports;      ///< arm i: A(j, k) = 1 where its joint j strictly supports k
  };

  /// \brief Values and partials of one state; the partials' columns are (dq | dv | dtau).
  struct DerivativesResult
  {
    GaussResult values;        ///< the Gauss solve at the state (status: GaussStatus bits)
    Eigen::MatrixXd ddq_dx;    ///< nv x 3nv
    Eigen::MatrixXd h_dx;      ///< 6N x 3nv, rows 6i..6i+5: h_i
    Matrix6x a_o_dx;           ///< 6 x 3nv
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
  /// \param[in] W  external object wrench per state (B x 6), or an empty matrix for none
  ///
  void gaussDerivativesBatch(
    const pinocchio::Model & model,
    const ChainConstants & chain,
    GaussOptions options,
    const Eigen::Ref<const RowMatrixXd> & Q,
    const Eigen::Ref<const RowMatrixXd> & V,
    const Eigen::Ref<const RowMatrixXd> & T,
    const Eigen::Ref<const RowMatrixXd> & W,
    int threads,
    DerivativesBatch & out);
} // namespace coop_pin
