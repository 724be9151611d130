// Lemma 3's per-sample model-error terms (3.75)-(3.76) over B samples, on Pinocchio's C++ API.
//
// Knows nothing of Python: the caller passes the models (read only) and the output; every
// worker thread makes its own Data and scratch, so nothing mutable is shared. The Python
// reference is coop_pin/robust/model_errors.py (error_terms) on the models of
// coop_pin/robust/sweep.py (UncertainSet.true_model, the estimates of robust/uncertain_models.py);
// this file computes the same models and terms (one kinematic pass for every model, the norms as extreme
// eigenvalues), equal to round-off within each term's backward-error bound. Joint space has no
// frame; gravity is each model's.
#pragma once

#include <vector>

#include <Eigen/Core>

#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>

#include "coop_pin/gauss.hpp" // RowMatrixXd

namespace coop_pin
{
  /// Joint counts the kernel is compiled for (fixed-size matrices: every arm of the registry has 6 or 7);
  /// other arms use the reference.
  constexpr int LEMMA3_MIN_NV = 6, LEMMA3_MAX_NV = 7;

  /// The columns of lemma3Terms' output, in their order: X(ID, name, meaning) per term. The one list
  /// of the terms on the C++ side: it makes the enum Lemma3Term and LEMMA3_TERM_NAMES, which the
  /// binding exposes as `_kernels.LEMMA3_TERMS`, the names of coop_pin.robust.model_errors.ModelErrorTerms'
  /// fields that robust/compiled_terms.py builds its record by.
#define COOP_PIN_LEMMA3_TERMS(X)                                                                       \
  X(ALPHA, alpha, "||I - Lambda^-1 Lambda_hat|| (3.75), spectral norm")                              \
  X(PHI, phi, "||Gamma_hat - Gamma|| (3.76), N m")                                                    \
  X(INV_INERTIA_NORM, inv_inertia_norm, "||Lambda^-1|| = 1 / lambda_min(Lambda), 1/(kg m^2)")          \
  X(INERTIA_NORM, inertia_norm, "||Lambda|| = lambda_max(Lambda), kg m^2")                           \
  X(INV_PHI, inv_phi, "||Lambda^-1 (Gamma_hat - Gamma)||, rad/s^2")                                  \
  X(ALPHA_RADIUS, alpha_radius, "max |1 - eig(Lambda_hat, Lambda)|, spectral radius of I - Lambda^-1 Lambda_hat") \
  X(COND, cond, "lambda_max(Lambda) / lambda_min(Lambda)")                                           \
  X(INERTIA_ERROR, inertia_error, "||Lambda_hat - Lambda||, kg m^2")                                 \
  X(SYM_DEFICIT, sym_deficit, "-lambda_min(sym(Lambda^-1 Lambda_hat))")                              \
  X(ESTIMATE_NORM, estimate_norm, "||Lambda_hat|| = lambda_max(Lambda_hat), kg m^2")                 \
  X(INV_PHI_WEIGHTED, inv_phi_weighted, "||Lambda_hat^1/2 Lambda^-1 (Gamma_hat - Gamma)||")

  /// Row index of each term in lemma3Terms' output (COOP_PIN_LEMMA3_TERMS).
  enum Lemma3Term : int
  {
#define COOP_PIN_LEMMA3_ENUM(id, name, meaning) id,
    COOP_PIN_LEMMA3_TERMS(COOP_PIN_LEMMA3_ENUM)
#undef COOP_PIN_LEMMA3_ENUM
    LEMMA3_TERM_COUNT ///< number of rows
  };

  /// The terms' names, indexed by Lemma3Term (the field names of ModelErrorTerms).
  constexpr const char * LEMMA3_TERM_NAMES[LEMMA3_TERM_COUNT] = {
#define COOP_PIN_LEMMA3_NAME(id, name, meaning) #name,
    COOP_PIN_LEMMA3_TERMS(COOP_PIN_LEMMA3_NAME)
#undef COOP_PIN_LEMMA3_NAME
  };

  /// Status bits of one sample (0: its terms are written).
  enum Lemma3Status : int
  {
    LEMMA3_NOT_SPD = 1, ///< Lambda is not positive definite (a pivot <= 0 or not finite); the sample's terms are NaN
    LEMMA3_FAILED = 2   ///< the sample threw (e.g. out of memory); its terms are NaN
  };

  /// \brief The true robot and the estimate of one sweep (pointers to models owned by the caller).
  ///
  /// True model at payload fraction t: Lambda = Lambda_lo + t (Lambda_hi - Lambda_lo), likewise
  /// Gamma (exact: both are linear in the payload's inertia). true_hi must be true_lo with one
  /// body's inertia changed (lemma3Payload; UncertainSet's ends are), so the difference is the
  /// payload's dynamic parameters on that body, not a second model. Estimate:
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

  /// \brief The payload of a sweep: the body whose inertia true_hi changes, and that inertia at both ends (body frame).
  struct Lemma3Payload
  {
    pinocchio::JointIndex joint = 0; ///< the body that carries it; 0: none (true_hi's inertias are true_lo's)
    pinocchio::Inertia lo = pinocchio::Inertia::Zero(), hi = pinocchio::Inertia::Zero();
  };

  /// The payload that makes `hi` out of `lo`.
  /// \throws std::invalid_argument unless hi is lo (same tree, joints, placements, armature,
  ///         rotor parameters, gravity) with at most one body's inertia changed
  Lemma3Payload lemma3Payload(const pinocchio::Model & lo, const pinocchio::Model & hi);

  ///
  /// \brief Lemma 3's terms at B samples (rows of Q, V, t), on `threads` threads, each with its own Data.
  ///
  /// Per sample: one kinematic pass (computeJointJacobians) shared by every model of true_lo's
  /// kinematics and gravity. Then, 8 samples at a time side by side (the sample index innermost, so
  /// that each operation runs across them in SIMD lanes; lemma3_block.inc): world velocities and
  /// bias accelerations, Lambda and Gamma = rnea(q, v, 0) by the world-frame crba and rnea
  /// recursions over them, of the true model at t (Lemma3Models: the low end's bodies plus t times
  /// the payload's dynamic parameters on its body) and of the estimate, and with Lambda = L L^T
  /// (Cholesky), E = I - Lambda^-1 Lambda_hat and b = Lambda^-1 (Gamma_hat - Gamma):
  /// the 2-norms and eigenvalues of Lemma3Term as extreme
  /// eigenvalues of symmetric matrices (Householder tridiagonalization, then Laguerre's iteration
  /// from the Gershgorin bounds for the extremes wanted, Lambda's smallest from 1 / trace(Lambda^-1),
  /// no eigenvectors): eig(Lambda), eig(E^T E) (alpha = sqrt of its largest),
  /// eig(L^-1 Lambda_hat L^-T) (= eig(Lambda_hat, Lambda)), eig(sym(Lambda^-1 Lambda_hat)),
  /// eig(Lambda_hat), eig(Lambda_hat - Lambda), each to c eps times the matrix's norm.
  ///
  /// \param[in] Q, V  joint positions (rad) and velocities (rad/s), B x nv
  /// \param[in] t     payload fraction per sample (B), read only with models.true_hi
  /// No exception leaves a worker thread (detail::parallelRows): a sample that throws gets
  /// LEMMA3_FAILED, and the other samples are computed.
  ///
  /// \param[in] eigenvalues  false: only the terms of Gamma and Gamma_hat (PHI, INV_PHI,
  ///                 INV_PHI_WEIGHTED; the same values as with it) are computed, the other rows are
  ///                 NaN (no eigenvalue work: the refinement of one of those terms reads nothing else)
  /// \param[in] portable  true: the block code of the build's default instruction set even
  ///                 where lemma3Avx2() (the same bits: for checking that)
  /// \param[out] out     LEMMA3_TERM_COUNT x B: row j is term j (Lemma3Term) of every sample
  /// \param[out] status  B Lemma3Status bits
  /// \throws std::invalid_argument (before any work) for no true model, nv not in
  ///         [LEMMA3_MIN_NV, LEMMA3_MAX_NV], Q, V, t of other sizes, a model of another nv, or a
  ///         true_hi that is not true_lo with a payload (lemma3Payload)
  ///
  void lemma3Terms(
    const Lemma3Models & models,
    const Eigen::Ref<const RowMatrixXd> & Q,
    const Eigen::Ref<const RowMatrixXd> & V,
    const Eigen::Ref<const Eigen::VectorXd> & t,
    int threads,
    RowMatrixXd & out,
    Eigen::VectorXi & status,
    bool eigenvalues = true,
    bool portable = false);

  /// Whether lemma3Terms runs the AVX2 copy of its block code: this build has it (g++ on x86-64)
  /// and this CPU has AVX2. Both copies do the same operations in the same order (no FMA), so
  /// they give the same bits; the AVX2 one runs twice as many samples per instruction.
  bool lemma3Avx2();

  ///
  /// \brief The models lemma3Terms computes its terms from, at B samples on this thread: row k of
  /// `inertia` and `estimate_inertia` is Lambda and Lambda_hat of sample k (row-major, nv * nv),
  /// of `bias` and `estimate_bias` Gamma and Gamma_hat (nv). For checking the kernel's passes
  /// against Pinocchio's crba and rnea; arguments and exceptions as lemma3Terms'.
  ///
  void lemma3Models(
    const Lemma3Models & models,
    const Eigen::Ref<const RowMatrixXd> & Q,
    const Eigen::Ref<const RowMatrixXd> & V,
    const Eigen::Ref<const Eigen::VectorXd> & t,
    RowMatrixXd & inertia,
    RowMatrixXd & bias,
    RowMatrixXd & estimate_inertia,
    RowMatrixXd & estimate_bias);

  ///
  /// \brief The floor of lemma3Terms' per-sample cost: Pinocchio's crba and rnea(q, v, 0) of `model`
  /// at each row of Q, V (B x nv), on this thread, the two passes a kernel with its own estimate
  /// cannot do without. Returns the sum of every M(0, 0) and tau(0) (so that no pass is left out).
  /// \throws std::invalid_argument for Q, V not B x model.nv
  ///
  double lemma3Floor(const pinocchio::Model & model, const Eigen::Ref<const RowMatrixXd> & Q,
                     const Eigen::Ref<const RowMatrixXd> & V);

} // namespace coop_pin
