// Lemma 3's per-sample model-error terms (3.75)-(3.76) over B samples, on Pinocchio's C++ API.
//
// Knows nothing of Python: the caller passes the models (read only) and the output; every
// worker thread makes its own Data and scratch, so nothing mutable is shared. The Python
// reference is coop_pin/robust/terms.py (error_terms) on the models of
// coop_pin/robust/bounds.py (UncertainSet.true_model, the estimates of robust/uncertainty.py);
// this file follows it step by step. Joint space has no frame; gravity is each model's.
#pragma once

#include <Eigen/Core>

#include <pinocchio/multibody.hpp>

#include "coop_pin/gauss.hpp" // RowMatrixXd

namespace coop_pin
{
  /// Joint counts the kernel is compiled for (fixed-size matrices: every arm of the registry has 6 or 7);
  /// other arms use the reference.
  constexpr int LEMMA3_MIN_NV = 6, LEMMA3_MAX_NV = 7;

  /// Rows of lemma3Terms' output: the fields of coop_pin.robust.terms.ModelErrorTerms, in their order.
  enum Lemma3Term : int
  {
    ALPHA,            ///< ||I - Lambda^-1 Lambda_hat|| (3.75), spectral norm
    PHI,              ///< ||Gamma_hat - Gamma|| (3.76), N m
    INV_INERTIA_NORM, ///< ||Lambda^-1|| = 1 / lambda_min(Lambda), 1/(kg m^2)
    INERTIA_NORM,     ///< ||Lambda|| = lambda_max(Lambda), kg m^2
    INV_PHI,          ///< ||Lambda^-1 (Gamma_hat - Gamma)||, rad/s^2
    ALPHA_RADIUS,     ///< max |1 - eig(Lambda_hat, Lambda)|, spectral radius of I - Lambda^-1 Lambda_hat
    COND,             ///< lambda_max(Lambda) / lambda_min(Lambda)
    INERTIA_ERROR,    ///< ||Lambda_hat - Lambda||, kg m^2
    SYM_DEFICIT,      ///< -lambda_min(sym(Lambda^-1 Lambda_hat))
    ESTIMATE_NORM,    ///< ||Lambda_hat|| = lambda_max(Lambda_hat), kg m^2
    INV_PHI_WEIGHTED, ///< ||Lambda_hat^1/2 Lambda^-1 (Gamma_hat - Gamma)||
    LEMMA3_TERMS      ///< number of columns
  };

  /// \brief The true robot and the estimate of one sweep (pointers to models owned by the caller).
  ///
  /// True model at payload fraction t: Lambda = Lambda_lo + t (Lambda_hi - Lambda_lo), likewise
  /// Gamma (exact: both are linear in the payload mass), computed as the reference does, from both
  /// end models. (One crba and rnea with the bodies' dynamic parameters interpolated would be
  /// cheaper and exact too, but its round-off, amplified by cond(Lambda) ~ 4e4 and the cancellation
  /// in Gamma_hat - Gamma, moved ||Lambda^-1 (Gamma_hat - Gamma)|| by up to 2.7e-12 relative.) Estimate:
  /// Lambda_hat from `estimate`'s crba, or c I without one; Gamma_hat from `gamma`'s
  /// rnea(q, v, 0), or zero without one.
  struct Lemma3Models
  {
    const pinocchio::Model * true_lo = nullptr;  ///< true robot at the low end of the payload range
    const pinocchio::Model * true_hi = nullptr;  ///< at the high end; nullptr: a point range (t unused)
    const pinocchio::Model * estimate = nullptr; ///< source of Lambda_hat; nullptr: Lambda_hat = c I
    double c = 0.;                               ///< the diagonal estimate, kg m^2
    const pinocchio::Model * gamma = nullptr;    ///< source of Gamma_hat; nullptr: Gamma_hat = 0
  };

  ///
  /// \brief Lemma 3's terms at B samples (rows of Q, V, t), on `threads` threads, each with its own Data.
  ///
  /// Per sample: Lambda (crba, upper triangle mirrored) and Gamma = rnea(q, v, 0) of the true
  /// model at t (Lemma3Models), Lambda_hat and Gamma_hat of the estimate; then, with Lambda = L L^T (Cholesky),
  /// E = I - Lambda^-1 Lambda_hat and b = Lambda^-1 (Gamma_hat - Gamma), the 2-norms and
  /// eigenvalues of Lemma3Term from symmetric eigenvalue problems: eig(Lambda), eig(E^T E)
  /// (alpha = sqrt of its largest), eig(L^-1 Lambda_hat L^-T) (= eig(Lambda_hat, Lambda)),
  /// eig(sym(Lambda^-1 Lambda_hat)), eig(Lambda_hat), eig(Lambda_hat - Lambda).
  ///
  /// \param[in] Q, V  joint positions (rad) and velocities (rad/s), B x nv
  /// \param[in] t     payload fraction per sample (B), read only with models.true_hi
  /// \param[out] out  LEMMA3_TERMS x B: row j is term j (Lemma3Term) of every sample
  /// \return false if some Lambda was not positive definite (out is then incomplete)
  ///
  bool lemma3Terms(
    const Lemma3Models & models,
    const Eigen::Ref<const RowMatrixXd> & Q,
    const Eigen::Ref<const RowMatrixXd> & V,
    const Eigen::Ref<const Eigen::VectorXd> & t,
    int threads,
    RowMatrixXd & out);

} // namespace coop_pin
