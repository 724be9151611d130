// Implementation of lemma3.hpp: Lemma 3's per-sample terms of coop_pin/robust/model_errors.py.
#include "coop_pin/lemma3.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "coop_pin/parallel_rows.hpp"

namespace coop_pin
{
  namespace
  {
    using Sample = Eigen::Matrix<double, LEMMA3_TERM_COUNT, 1>;

    /// Scratch of one worker thread for arms of N joints: a Data per model, the Cholesky factor,
    /// the payload's Jacobian.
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
        if (m.estimate)
          est.emplace(*m.estimate);
        if (m.gamma && m.gamma != m.estimate)
          gam.emplace(*m.gamma);
      }

      pinocchio::Data lo;
      std::optional<pinocchio::Data> est, gam; // gam only when Gamma_hat comes from another model than Lambda_hat
      Eigen::VectorXd q, v, zero;
      Eigen::LLT<Mat> llt;
      Mat L, Lh, W, LinvLh, A;
      Vec G, Gh, dG, b;
      Eigen::Matrix<double, 6, N> Jb, F; // the payload body's Jacobian (body frame) and dY Jb
    };

    /// A symmetric tridiagonal matrix: diagonal d, off-diagonal e (e(k) couples k and k + 1; e(N - 1) = 0).
    template<int N>
    struct Tridiagonal
    {
      Eigen::Matrix<double, N, 1> d, e;
    };

    /// Householder reduction of the symmetric A (both triangles read) to tridiagonal form Q^T A Q = T. Plain
    /// loops on a fixed-size copy, which unroll (Eigen's blocked reduction costs more than its
    /// ~4 N^3 / 3 flops at N = 6, 7). Backward stable: eig(T) = eig(A + dA), ||dA|| <= c eps ||A||
    /// (Golub, Van Loan, Matrix Computations, 4th ed., 8.3.1).
    template<int N>
    void tridiagonalize(const Eigen::Matrix<double, N, N> & A0, Tridiagonal<N> & T)
    {
      auto & d = T.d;
      auto & e = T.e;
      double A[N][N], v[N], p[N];
      for (int i = 0; i < N; ++i)
        for (int j = 0; j < N; ++j)
          A[i][j] = A0(i, j);
      e(N - 1) = 0.;
      for (int k = 0; k < N - 2; ++k)
      {
        d(k) = A[k][k];
        double tail = 0.; // ||A(k+2:, k)||^2
        for (int i = k + 2; i < N; ++i)
          tail += A[i][k] * A[i][k];
        const double x0 = A[k + 1][k];
        if (tail == 0.) // already tridiagonal in this column
        {
          e(k) = x0;
          continue;
        }
        const double alpha = x0 > 0. ? -std::sqrt(x0 * x0 + tail) : std::sqrt(x0 * x0 + tail);
        v[k + 1] = x0 - alpha; // H = I - beta v v^T maps A(k+1:, k) to alpha e_1
        for (int i = k + 2; i < N; ++i)
          v[i] = A[i][k];
        const double beta = 1. / (alpha * (alpha - x0)); // 2 / v^T v
        double K = 0.;
        for (int i = k + 1; i < N; ++i) // p = beta A v, then w = p - (beta / 2)(v^T p) v
        {
          double s = 0.;
          for (int j = k + 1; j < N; ++j)
            s += A[i][j] * v[j];
          p[i] = beta * s;
          K += v[i] * p[i];
        }
        K *= 0.5 * beta;
        for (int i = k + 1; i < N; ++i)
          p[i] -= K * v[i];
        for (int i = k + 1; i < N; ++i) // A <- H A H = A - v w^T - w v^T on the trailing block
          for (int j = k + 1; j < N; ++j)
            A[i][j] -= v[i] * p[j] + p[i] * v[j];
        e(k) = alpha;
      }
      d(N - 2) = A[N - 2][N - 2];
      d(N - 1) = A[N - 1][N - 1];
      e(N - 2) = A[N - 1][N - 2];
    }

    /// One extreme eigenvalue wanted: of which tridiagonal matrix, the largest or the smallest.
    struct Wanted
    {
      int matrix;
      bool largest;
    };

    /// The extreme eigenvalues `wanted` of the symmetric tridiagonal matrices T (tridiagonalize)
    /// into x, by Laguerre's iteration on p(x) = det(x I - T) from the Gershgorin bounds: for a
    /// polynomial with real roots it converges monotonically (cubically for a simple root) from
    /// outside the spectrum to the extreme root. S1 = p'/p = sum 1/(x - lambda_i) and
    /// S2 = sum 1/(x - lambda_i)^2 come from the ratios r_k = u_k / u_(k-1) of the leading
    /// minors' recurrence u_k = (x - d_k) u_(k-1) - e_(k-1)^2 u_(k-2) (the pivots of the LDL^T
    /// of x I - T, as in a Sturm count; a zero pivot is replaced by a tiny one, as LAPACK's
    /// dstebz does) and their derivatives. An iteration stops when sqrt(N / S2), which bounds
    /// the distance from x to the nearest eigenvalue (here the extreme one), is below 2 eps times
    /// the Gershgorin scale of its matrix: the result is within c eps ||T|| of eig(T). All M
    /// iterations advance in one loop, so that their division chains overlap.
    template<int N, int M, int K>
    void extremeEigenvalues(const Tridiagonal<N> (&T)[K], const Wanted (&wanted)[M], double (&x)[M])
    {
      double tol[M], tiny[M];
      bool run[M];
      for (int s = 0; s < M; ++s)
      {
        const Tridiagonal<N> & t = T[wanted[s].matrix];
        double lo = t.d(0), hi = t.d(0);
        for (int k = 0; k < N; ++k)
        {
          const double r = std::abs(t.e(k)) + (k > 0 ? std::abs(t.e(k - 1)) : 0.);
          lo = std::min(lo, t.d(k) - r);
          hi = std::max(hi, t.d(k) + r);
        }
        const double scale = std::max(std::abs(lo), std::abs(hi));
        x[s] = wanted[s].largest ? hi : lo;
        tol[s] = 2. * std::numeric_limits<double>::epsilon() * scale;
        tiny[s] = std::numeric_limits<double>::min() * (1. + scale);
        run[s] = scale > 0.;
      }
      for (int it = 0; it < 64; ++it)
      {
        double ik[M], rd[M], rdd[M], S1[M], dS1[M]; // 1/r_k, r_k', r_k'', p'/p, (p'/p)'
        for (int s = 0; s < M; ++s)
        {
          const double r = x[s] - T[wanted[s].matrix].d(0);
          ik[s] = 1. / (std::abs(r) < tiny[s] ? tiny[s] : r);
          rd[s] = 1.;
          rdd[s] = 0.;
          S1[s] = ik[s];
          dS1[s] = -ik[s] * ik[s];
        }
        for (int k = 1; k < N; ++k)
          for (int s = 0; s < M; ++s)
          {
            const Tridiagonal<N> & t = T[wanted[s].matrix];
            const double q = t.e(k - 1) * t.e(k - 1) * ik[s]; // r_k = x - d_k - e_(k-1)^2 / r_(k-1)
            const double r = x[s] - t.d(k) - q;
            rdd[s] = q * ik[s] * (rdd[s] - 2. * rd[s] * rd[s] * ik[s]);
            rd[s] = 1. + q * rd[s] * ik[s];
            ik[s] = 1. / (std::abs(r) < tiny[s] ? tiny[s] : r);
            const double u = rd[s] * ik[s];
            S1[s] += u;
            dS1[s] += rdd[s] * ik[s] - u * u;
          }
        bool any = false;
        for (int s = 0; s < M; ++s)
        {
          const double S2 = -dS1[s];
          if (!run[s] || tol[s] * tol[s] * S2 >= N) // sqrt(N / S2) <= tol: within tol of the extreme eigenvalue
          {
            run[s] = false;
            continue;
          }
          const double disc = std::sqrt(std::max((N - 1) * (N * S2 - S1[s] * S1[s]), 0.));
          const double xn = x[s] - N / (S1[s] > 0. ? S1[s] + disc : S1[s] - disc);
          run[s] = wanted[s].largest ? xn < x[s] : xn > x[s]; // no more monotone progress: round-off level
          if (run[s])
            x[s] = xn;
          any = any || run[s];
        }
        if (!any)
          return;
      }
    }

    /// Lambda(q) of `model` (crba, upper triangle mirrored as robust/uncertain_models.py does) into L;
    /// the WORLD convention also leaves data.oMi and the world Jacobian columns data.J.
    template<typename Mat>
    void inertia(const pinocchio::Model & model, pinocchio::Data & data, const Eigen::VectorXd & q, Mat & L,
                 pinocchio::Convention convention)
    {
      const Eigen::Ref<const Eigen::VectorXd> qr(q); // the type libpinocchio instantiates crba for (not compiled here)
      pinocchio::crba(model, data, qr, convention);
      L = data.M;
      L.template triangularView<Eigen::StrictlyLower>() = L.transpose();
    }

    /// The payload's part of the true model at fraction t, added to ws.L and ws.G after the low
    /// end's crba (WORLD) and rnea: with J_b the Jacobian of the payload's body b (body frame: the
    /// world columns data.J of the joints that support b, moved into b by oMi[b]^-1) and dY its
    /// inertia, Lambda += t J_b^T dY J_b and Gamma += t J_b^T (dY a_b + v_b x* dY v_b), a_b = a_gf[b]
    /// the body's bias acceleration minus gravity and v_b its velocity (rnea's). Exact: the high
    /// end's crba and rnea differ from the low end's by these terms alone. Fixed-size 6 x 6 and
    /// 6 x N products.
    template<int N>
    void addPayload(const Lemma3Payload & payload, double t, Workspace<N> & ws)
    {
      const pinocchio::JointIndex b = payload.joint;
      ws.Jb.noalias() = ws.lo.oMi[b].toActionMatrixInverse() * ws.lo.J.template leftCols<N>();
      for (const int c : payload.other_columns)
        ws.Jb.col(c).setZero();
      ws.F.noalias() = payload.dY.matrix() * ws.Jb;
      ws.L.noalias() += t * ws.Jb.transpose() * ws.F;
      const pinocchio::Motion & vb = ws.lo.v[b];
      const pinocchio::Force f = payload.dY * ws.lo.a_gf[b] + vb.cross(payload.dY * vb);
      ws.G.noalias() += t * ws.Jb.transpose() * f.toVector();
    }

    /// W = L^-1 of the lower triangular L (plain loops: Eigen's triangular solve with a matrix
    /// right-hand side takes its blocked path).
    template<typename Mat>
    void lowerInverse(const Mat & L, Mat & W)
    {
      const int n = int(L.rows());
      W.setZero();
      for (int j = 0; j < n; ++j)
      {
        W(j, j) = 1. / L(j, j);
        for (int i = j + 1; i < n; ++i)
        {
          double s = 0.;
          for (int k = j; k < i; ++k)
            s += L(i, k) * W(k, j);
          W(i, j) = -s / L(i, i);
        }
      }
    }

    /// Lambda, Gamma (true, at payload fraction t) and Lambda_hat, Gamma_hat into ws
    /// (robust/sweep.py UncertainSet.true_model, robust/uncertain_models.py); Gamma = rnea(q, v, 0).
    template<int N>
    void models(const Lemma3Models & m, const Lemma3Payload & payload, double t, Workspace<N> & ws)
    {
      inertia(*m.true_lo, ws.lo, ws.q, ws.L, pinocchio::Convention::WORLD);
      ws.G = pinocchio::rnea(*m.true_lo, ws.lo, ws.q, ws.v, ws.zero);
      if (payload.joint > 0)
        addPayload(payload, t, ws);
      if (m.estimate)
        inertia(*m.estimate, *ws.est, ws.q, ws.Lh, pinocchio::Convention::LOCAL);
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
      ws.llt.compute(ws.L); // Lambda = L L^T
      if (ws.llt.info() != Eigen::Success)
        return false;
      lowerInverse(ws.llt.matrixLLT(), ws.W); // W = L^-1 (lower triangle of matrixLLT), Lambda^-1 = W^T W
      ws.dG = ws.Gh - ws.G;
      ws.A.noalias() = ws.W * ws.Lh;
      ws.LinvLh.noalias() = ws.W.transpose() * ws.A;
      ws.b.noalias() = ws.W.transpose() * (ws.W * ws.dG);
      enum { LAMBDA, CONGRUENT, ETE, SYM, ESTIMATE, DIFFERENCE };
      Tridiagonal<N> T[6];
      tridiagonalize<N>(ws.L, T[LAMBDA]);
      tridiagonalize<N>(ws.A * ws.W.transpose(), T[CONGRUENT]); // L^-1 Lambda_hat L^-T: eig = eig(Lambda_hat, Lambda)
      ws.A = Mat::Identity() - ws.LinvLh;                        // E of (3.75); ||E|| = sqrt(lambda_max(E^T E))
      tridiagonalize<N>(ws.A.transpose() * ws.A, T[ETE]);
      tridiagonalize<N>(0.5 * (ws.LinvLh + ws.LinvLh.transpose()), T[SYM]);
      tridiagonalize<N>(ws.Lh, T[ESTIMATE]);
      tridiagonalize<N>(ws.Lh - ws.L, T[DIFFERENCE]);
      constexpr Wanted wanted[] = {{LAMBDA, false}, {LAMBDA, true}, {CONGRUENT, false}, {CONGRUENT, true},
                                   {ETE, true}, {SYM, false}, {ESTIMATE, true}, {DIFFERENCE, false},
                                   {DIFFERENCE, true}};
      double x[9];
      extremeEigenvalues<N>(T, wanted, x);
      const double lmin = x[0], lmax = x[1];
      r(ALPHA_RADIUS) = std::max(std::abs(1. - x[2]), std::abs(1. - x[3]));
      r(ALPHA) = std::sqrt(std::max(x[4], 0.));
      r(SYM_DEFICIT) = -x[5];
      r(ESTIMATE_NORM) = x[6];
      r(INERTIA_ERROR) = std::max(std::abs(x[7]), std::abs(x[8]));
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
      const Lemma3Models & m, const Lemma3Payload & payload, const Eigen::Ref<const RowMatrixXd> & Q,
      const Eigen::Ref<const RowMatrixXd> & V, const Eigen::Ref<const Eigen::VectorXd> & t, Eigen::Index begin,
      Eigen::Index end, RowMatrixXd & out, Eigen::VectorXi & status)
    {
      Workspace<N> ws(m);
      Sample terms;
      for (Eigen::Index k = begin; k < end; ++k)
      {
        try
        {
          ws.q = Q.row(k).transpose();
          ws.v = V.row(k).transpose();
          models(m, payload, m.true_hi ? t(k) : 0., ws);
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

  Lemma3Payload lemma3Payload(const pinocchio::Model & lo, const pinocchio::Model & hi)
  {
    const auto fail = [](const std::string & what)
    { throw std::invalid_argument("coop_pin: lemma3Payload: true_hi " + what + " (expected true_lo with one body's inertia changed)"); };
    if (hi.njoints != lo.njoints || hi.nv != lo.nv || hi.parents != lo.parents)
      fail("has another tree");
    if (hi.armature != lo.armature || hi.rotorInertia != lo.rotorInertia || hi.rotorGearRatio != lo.rotorGearRatio
        || hi.gravity != lo.gravity)
      fail("has another armature, rotor or gravity");
    Lemma3Payload payload;
    for (pinocchio::JointIndex j = 1; j < pinocchio::JointIndex(lo.njoints); ++j)
    {
      if (!(hi.joints[j] == lo.joints[j]) || !(hi.jointPlacements[j] == lo.jointPlacements[j]))
        fail("has another joint " + std::to_string(j));
      if (hi.inertias[j] == lo.inertias[j])
        continue;
      if (payload.joint > 0)
        fail("differs in the inertias of bodies " + std::to_string(payload.joint) + " and " + std::to_string(j));
      payload.joint = j;
      payload.dY = hi.inertias[j] - lo.inertias[j];
    }
    std::vector<bool> supports(lo.nv, false);
    for (const pinocchio::JointIndex j : lo.supports[payload.joint])
      for (int c = lo.idx_vs[j]; c < lo.idx_vs[j] + lo.nvs[j]; ++c)
        supports[c] = true;
    for (int c = 0; c < lo.nv; ++c)
      if (!supports[c])
        payload.other_columns.push_back(c);
    return payload;
  }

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
    const Lemma3Payload payload = models.true_hi ? lemma3Payload(*models.true_lo, *models.true_hi) : Lemma3Payload{};
    out.resize(LEMMA3_TERM_COUNT, B);
    status = Eigen::VectorXi::Zero(B);
    const auto fail = [&](Eigen::Index begin, Eigen::Index end)
    {
      status.segment(begin, end - begin).setConstant(LEMMA3_FAILED);
      out.middleCols(begin, end - begin).setConstant(std::numeric_limits<double>::quiet_NaN());
    };
    if (n == 7)
      detail::parallelRows(
        B, threads, [&](Eigen::Index begin, Eigen::Index end) { rows<7>(models, payload, Q, V, t, begin, end, out, status); },
        fail);
    else
      detail::parallelRows(
        B, threads, [&](Eigen::Index begin, Eigen::Index end) { rows<6>(models, payload, Q, V, t, begin, end, out, status); },
        fail);
  }
} // namespace coop_pin
