// Implementation of lemma3.hpp: Lemma 3's per-sample terms, coop_pin/robust/model_errors.py step by step.
#include "coop_pin/lemma3.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "coop_pin/parallel_rows.hpp"

namespace coop_pin
{
  namespace
  {
    using Sample = Eigen::Matrix<double, LEMMA3_TERM_COUNT, 1>;

    /// Scratch of one worker thread for arms of N joints: a Data per model, the eigen solver, the Cholesky factor.
    template<int N>
    struct Workspace
    {
      using Mat = Eigen::Matrix<double, N, N>;
      using Vec = Eigen::Matrix<double, N, 1>;

      explicit Workspace(const Lemma3Models & m)
      : lo(*m.true_lo)
      , q(N), v(N), zero(Eigen::VectorXd::Zero(N))
      {
        // constructed in place: copying a Data would instantiate its joint variants' copies (a minute of compile)
        if (m.true_hi)
          hi.emplace(*m.true_hi);
        if (m.estimate)
          est.emplace(*m.estimate);
        if (m.gamma && m.gamma != m.estimate)
          gam.emplace(*m.gamma);
      }

      pinocchio::Data lo;
      std::optional<pinocchio::Data> hi, est, gam; // gam only when Gamma_hat comes from another model than Lambda_hat
      Eigen::VectorXd q, v, zero;
      Eigen::SelfAdjointEigenSolver<Mat> eig;
      Eigen::LLT<Mat> llt;
      Mat L, L1, Lh, W, LinvLh, A;
      Vec G, G1, Gh, dG, b;

      /// Smallest and largest eigenvalue of the symmetric A (its lower triangle is read).
      std::pair<double, double> extremeEigenvalues(const Mat & A)
      {
        eig.compute(A, Eigen::EigenvaluesOnly);
        return {eig.eigenvalues()(0), eig.eigenvalues()(N - 1)};
      }
    };

    /// Lambda(q) of `model` (crba, upper triangle mirrored as robust/uncertain_models.py does) into L.
    template<typename Mat>
    void inertia(const pinocchio::Model & model, pinocchio::Data & data, const Eigen::VectorXd & q, Mat & L)
    {
      const Eigen::Ref<const Eigen::VectorXd> qr(q); // the type libpinocchio instantiates crba for (not compiled here)
      pinocchio::crba(model, data, qr);
      L = data.M;
      L.template triangularView<Eigen::StrictlyLower>() = L.transpose();
    }

    /// Lambda, Gamma (true, at payload fraction t) and Lambda_hat, Gamma_hat into ws
    /// (robust/sweep.py UncertainSet.true_model, robust/uncertain_models.py); Gamma = rnea(q, v, 0).
    template<int N>
    void models(const Lemma3Models & m, double t, Workspace<N> & ws)
    {
      inertia(*m.true_lo, ws.lo, ws.q, ws.L);
      ws.G = pinocchio::rnea(*m.true_lo, ws.lo, ws.q, ws.v, ws.zero);
      if (m.true_hi)
      {
        inertia(*m.true_hi, *ws.hi, ws.q, ws.L1);
        ws.G1 = pinocchio::rnea(*m.true_hi, *ws.hi, ws.q, ws.v, ws.zero);
        ws.L += t * (ws.L1 - ws.L);
        ws.G += t * (ws.G1 - ws.G);
      }
      if (m.estimate)
        inertia(*m.estimate, *ws.est, ws.q, ws.Lh);
      else
        ws.Lh = m.c * Workspace<N>::Mat::Identity();
      if (!m.gamma)
        ws.Gh.setZero();
      else
        ws.Gh = pinocchio::rnea(*m.gamma, m.gamma == m.estimate ? *ws.est : *ws.gam, ws.q, ws.v, ws.zero);
    }

    /// The LEMMA3_TERM_COUNT terms of one sample from ws.L, G, Lh, Gh (robust/model_errors.py error_terms);
    /// false if Lambda is not positive definite.
    template<int N>
    bool sampleTerms(Workspace<N> & ws, Sample & r)
    {
      using Mat = typename Workspace<N>::Mat;
      const auto [lmin, lmax] = ws.extremeEigenvalues(ws.L);
      ws.llt.compute(ws.L); // Lambda = L L^T
      if (ws.llt.info() != Eigen::Success)
        return false;
      ws.W = ws.llt.matrixL().solve(Mat::Identity()); // W = L^-1, Lambda^-1 = W^T W
      ws.dG = ws.Gh - ws.G;
      ws.A.noalias() = ws.W * ws.Lh;
      ws.LinvLh.noalias() = ws.W.transpose() * ws.A;
      ws.b.noalias() = ws.W.transpose() * (ws.W * ws.dG);
      // eig(L^-1 Lambda_hat L^-T) = eig(Lambda_hat, Lambda)
      const auto [gmin, gmax] = ws.extremeEigenvalues(ws.A * ws.W.transpose());
      r(ALPHA_RADIUS) = std::max(std::abs(1. - gmin), std::abs(1. - gmax));
      ws.A = Mat::Identity() - ws.LinvLh; // E of (3.75); ||E|| = sqrt(lambda_max(E^T E))
      r(ALPHA) = std::sqrt(std::max(ws.extremeEigenvalues(ws.A.transpose() * ws.A).second, 0.));
      r(SYM_DEFICIT) = -ws.extremeEigenvalues(0.5 * (ws.LinvLh + ws.LinvLh.transpose())).first;
      r(ESTIMATE_NORM) = ws.extremeEigenvalues(ws.Lh).second;
      const auto [dmin, dmax] = ws.extremeEigenvalues(ws.Lh - ws.L);
      r(INERTIA_ERROR) = std::max(std::abs(dmin), std::abs(dmax));
      r(INV_PHI_WEIGHTED) = std::sqrt(std::max(ws.b.dot(ws.Lh * ws.b), 0.));
      r(PHI) = ws.dG.norm();
      r(INV_PHI) = ws.b.norm();
      r(INV_INERTIA_NORM) = 1. / lmin;
      r(INERTIA_NORM) = lmax;
      r(COND) = lmax / lmin;
      return true;
    }

    /// Samples [begin, end) into their columns of out and their status, with this thread's own
    /// workspace; a sample that fails gets NaN terms and its status bit.
    template<int N>
    void rows(
      const Lemma3Models & m, const Eigen::Ref<const RowMatrixXd> & Q, const Eigen::Ref<const RowMatrixXd> & V,
      const Eigen::Ref<const Eigen::VectorXd> & t, Eigen::Index begin, Eigen::Index end, RowMatrixXd & out,
      Eigen::VectorXi & status)
    {
      Workspace<N> ws(m);
      Sample terms;
      for (Eigen::Index k = begin; k < end; ++k)
      {
        try
        {
          ws.q = Q.row(k).transpose();
          ws.v = V.row(k).transpose();
          models(m, m.true_hi ? t(k) : 0., ws);
          status[k] = sampleTerms(ws, terms) ? 0 : LEMMA3_NOT_SPD;
        }
        catch (...)
        {
          status[k] = LEMMA3_FAILED;
        }
        if (status[k])
          terms.setConstant(std::numeric_limits<double>::quiet_NaN());
        out.col(k) = terms;
      }
    }
  } // namespace

  void lemma3Terms(
    const Lemma3Models & models,
    const Eigen::Ref<const RowMatrixXd> & Q,
    const Eigen::Ref<const RowMatrixXd> & V,
    const Eigen::Ref<const Eigen::VectorXd> & t,
    int threads,
    RowMatrixXd & out,
    Eigen::VectorXi & status)
  {
    const Eigen::Index B = Q.rows(), n = Q.cols();
    if (!models.true_lo || n < LEMMA3_MIN_NV || n > LEMMA3_MAX_NV || V.rows() != B || V.cols() != n
        || (models.true_hi && t.size() != B))
      throw std::invalid_argument("coop_pin: lemma3Terms: no true model, nv not in [LEMMA3_MIN_NV, "
                                  "LEMMA3_MAX_NV], or Q, V, t disagree");
    for (const pinocchio::Model * m : {models.true_lo, models.true_hi, models.estimate, models.gamma})
      if (m && (m->nq != n || m->nv != n))
        throw std::invalid_argument("coop_pin: lemma3Terms: a model's nq, nv differ from the columns of Q");
    out.resize(LEMMA3_TERM_COUNT, B);
    status = Eigen::VectorXi::Zero(B);
    const auto fail = [&](Eigen::Index begin, Eigen::Index end)
    {
      status.segment(begin, end - begin).setConstant(LEMMA3_FAILED);
      out.middleCols(begin, end - begin).setConstant(std::numeric_limits<double>::quiet_NaN());
    };
    if (n == 7)
      detail::parallelRows(
        B, threads, [&](Eigen::Index begin, Eigen::Index end) { rows<7>(models, Q, V, t, begin, end, out, status); },
        fail);
    else
      detail::parallelRows(
        B, threads, [&](Eigen::Index begin, Eigen::Index end) { rows<6>(models, Q, V, t, begin, end, out, status); },
        fail);
  }
} // namespace coop_pin
