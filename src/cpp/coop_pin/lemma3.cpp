// Implementation of lemma3.hpp: Lemma 3's per-sample terms of coop_pin/robust/model_errors.py.
#include "coop_pin/lemma3.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "coop_pin/parallel_rows.hpp"

// Whether this build has the AVX2 copy of lemma3Terms' block code (g++ on x86-64).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define COOP_PIN_LEMMA3_AVX2 1
#else
#define COOP_PIN_LEMMA3_AVX2 0
#endif

namespace coop_pin
{
  namespace
  {
    /// Whether `other` has `model`'s tree, joints, joint placements and gravity: then the two differ in
    /// their inertias and armature alone, and `other`'s passes take `model`'s kinematics.
    bool sharesKinematics(const pinocchio::Model & model, const pinocchio::Model & other)
    {
      if (&model == &other)
        return true;
      if (other.njoints != model.njoints || other.parents != model.parents || other.gravity != model.gravity)
        return false;
      for (pinocchio::JointIndex j = 1; j < pinocchio::JointIndex(model.njoints); ++j)
        if (!(other.joints[j] == model.joints[j]) || !(other.jointPlacements[j] == model.jointPlacements[j]))
          return false;
      return true;
    }

    /// A body's inertia as its linear dynamic parameters about a frame's origin: mass m (kg), first
    /// moment h = m c (kg m, c the COM), rotational inertia about the origin I (kg m^2, symmetric:
    /// xx, xy, xz, yy, yz, zz). Sums and scalings of bodies are sums and scalings of these (the
    /// payload's fraction t of dY is t dP).
    struct Parameters
    {
      double m = 0., h[3] = {}, I[6] = {};

      /// The parameters of Y in its body frame: I = I_c + m (|c|^2 1 - c c^T) (parallel axes).
      static Parameters of(const pinocchio::Inertia & Y)
      {
        const Eigen::Vector3d c = Y.lever(), h = Y.mass() * c;
        const Eigen::Matrix3d I =
          Y.inertia().matrix() + Y.mass() * (c.squaredNorm() * Eigen::Matrix3d::Identity() - c * c.transpose());
        return {Y.mass(), {h(0), h(1), h(2)}, {I(0, 0), I(0, 1), I(0, 2), I(1, 1), I(1, 2), I(2, 2)}};
      }

      /// These parameters less o's.
      Parameters minus(const Parameters & o) const
      {
        Parameters d{m - o.m};
        for (int c = 0; c < 3; ++c)
          d.h[c] = h[c] - o.h[c];
        for (int c = 0; c < 6; ++c)
          d.I[c] = I[c] - o.I[c];
        return d;
      }
    };

    /// One model's inertias in the form the passes use: its bodies' Parameters (body frames; none for the universe).
    std::vector<Parameters> bodyParameters(const pinocchio::Model * model)
    {
      std::vector<Parameters> P(model ? model->njoints : 0);
      for (pinocchio::JointIndex i = 1; i < P.size(); ++i)
        P[i] = Parameters::of(model->inertias[i]);
      return P;
    }

    /// The bodies of a sweep's models, made once and read by every thread: the Parameters of true_lo,
    /// the estimate and the gamma model, and the payload dP = P(hi) - P(lo) of body `payload`
    /// (0: none), so that the true model at fraction t has body `payload` at P(lo) + t dP.
    struct Bodies
    {
      explicit Bodies(const Lemma3Models & m, const Lemma3Payload & payload)
      : lo(bodyParameters(m.true_lo)), estimate(bodyParameters(m.estimate)), gamma(bodyParameters(m.gamma))
      , payload(payload.joint)
      {
        if (payload.joint > 0)
          dP = Parameters::of(payload.hi).minus(Parameters::of(payload.lo));
      }

      std::vector<Parameters> lo, estimate, gamma;
      pinocchio::JointIndex payload;
      Parameters dP;
    };

    /// One model as blockVelocities and blockPasses read it, for arms of N one-axis joints (joint i,
    /// 1 <= i <= N, has the velocity column column[i]): its tree (parents; supports[i][0 .. depth[i]),
    /// the joints from the root to i), its armature per column, its gravity and its bodies'
    /// Parameters (body frames).
    template<int N>
    struct Chain
    {
      Chain(const pinocchio::Model & model, const std::vector<Parameters> & P)
      {
        for (int i = 1; i <= N; ++i)
        {
          parent[i] = int(model.parents[i]);
          column[i] = model.idx_vs[i];
          depth[i] = 0;
          for (const pinocchio::JointIndex j : model.supports[i])
            if (j > 0)
              supports[i][depth[i]++] = int(j);
          body[i] = P[i];
        }
        for (int c = 0; c < N; ++c)
          armature[c] = model.armature[c];
        for (int x = 0; x < 6; ++x)
          gravity[x] = model.gravity.toVector()(x);
      }

      int parent[N + 1], column[N + 1], depth[N + 1], supports[N + 1][N];
      double armature[N], gravity[6]; // gravity: a Motion (linear rows 0-2), m/s^2
      Parameters body[N + 1];
    };

    /// Samples per block: 8 lanes fill two AVX2 registers per operation.
    constexpr int BLOCK = 8;

    /// The kinematics of S samples side by side (lane s: sample s) that the passes read: per joint i
    /// its world placement (R row-major, p; computeJointJacobians' data.oMi), world spatial velocity
    /// ov_i and world spatial acceleration at qdd = 0 minus gravity oa_i (blockVelocities), and per
    /// velocity column c the world Jacobian column J_c (data.J; linear rows 0-2, angular 3-5, as
    /// Motion) and the joint velocity v_c (rad/s).
    template<int N, int S>
    struct KinematicsBlock
    {
      double R[N + 1][9][S], p[N + 1][3][S], ov[N + 1][6][S], oa[N + 1][6][S], J[N][6][S], v[N][S];

      /// computeJointJacobians' data and the joint velocities v of one sample into lane s.
      void set(int s, const pinocchio::Data & data, const Eigen::VectorXd & qd)
      {
        for (int i = 1; i <= N; ++i)
        {
          const pinocchio::SE3 & M = data.oMi[i];
          for (int r = 0; r < 3; ++r)
          {
            for (int c = 0; c < 3; ++c)
              R[i][3 * r + c][s] = M.rotation()(r, c);
            p[i][r][s] = M.translation()(r);
          }
        }
        for (int c = 0; c < N; ++c)
        {
          for (int x = 0; x < 6; ++x)
            J[c][x][s] = data.J(x, c);
          v[c][s] = qd(c);
        }
      }
    };

    /// The symmetric matrices whose extreme eigenvalues give the terms (blockTerms).
    enum Symmetric : int
    {
      LAMBDA,     ///< Lambda
      CONGRUENT,  ///< L^-1 Lambda_hat L^-T: eig = eig(Lambda_hat, Lambda)
      ETE,        ///< E^T E, E = I - Lambda^-1 Lambda_hat of (3.75): ||E|| = sqrt(lambda_max(E^T E))
      SYM,        ///< sym(Lambda^-1 Lambda_hat)
      ESTIMATE,   ///< Lambda_hat
      DIFFERENCE, ///< Lambda_hat - Lambda
      SYMMETRIC_COUNT
    };

    /// S samples side by side, the sample index innermost: each sample's Lambda, Lambda_hat (full,
    /// symmetric), Gamma and Gamma_hat (blockTerms' input), and whether its Lambda is positive definite.
    template<int N, int S>
    struct Block
    {
      double L[N][N][S], Lh[N][N][S], G[N][S], Gh[N][S];
      bool spd[S];
    };

    /// M symmetric tridiagonal matrices, the matrix index innermost: diagonals d, off-diagonals e
    /// (e[k][m] couples k and k + 1 of matrix m; e[N - 1][m] = 0).
    template<int N, int M>
    struct Tridiagonals
    {
      double d[N][M], e[N][M];
    };

    /// One extreme eigenvalue wanted: of which tridiagonal matrix, the largest or the smallest, and
    /// where known a bound on it from outside the spectrum, tighter than Gershgorin's (NaN: none).
    /// Where only max |lambda - center| over the matrix's spectrum is wanted, `rival` is the index
    /// of the other extreme's Wanted: then only the side that wins, max(center - lambda_min,
    /// lambda_max - center), is found, and the other run stops where its bound shows it cannot win
    /// (its x is then that bound, not the eigenvalue: read it only in that maximum).
    struct Wanted
    {
      int matrix;
      bool largest;
      double bound = std::numeric_limits<double>::quiet_NaN();
      int rival = -1;
      double center = 0.;

      /// How far lambda reaches on this run's side of the center: lambda - center for the largest.
      double reach(double lambda) const { return largest ? lambda - center : center - lambda; }
    };

    /// Laguerre steps below which extremeEigenvalues tries whether the new iterate is already within
    /// tol (cubic convergence: the step before the last is about this small, at the scale 1).
    constexpr double BRACKET_STEP = 1e-6;

    // The block's passes and linear algebra twice: for the build's default instruction set, and for
    // AVX2 where g++ targets x86-64 (lemma3_block.inc: the same operations in the same order, the same bits).
    namespace baseline
    {
#include "coop_pin/lemma3_block.inc"
    } // namespace baseline
#if COOP_PIN_LEMMA3_AVX2
#pragma GCC push_options
#pragma GCC target("avx2")
    namespace avx2
    {
#include "coop_pin/lemma3_block.inc"
    } // namespace avx2
#pragma GCC pop_options
#endif

    /// f(copy) with the Copy (the block code's entry points) of the AVX2 copy where the CPU has AVX2
    /// and `portable` is false, else of the baseline one.
    template<typename F>
    void onCopy(bool portable, F && f)
    {
#if COOP_PIN_LEMMA3_AVX2
      if (!portable && lemma3Avx2())
        return f(avx2::Copy{});
#endif
      f(baseline::Copy{});
    }

    /// Scratch of one worker thread for arms of N joints: one sample's Data for computeJointJacobians
    /// of the true model and, where their kinematics differ from it, of the estimate's models; the
    /// block's kinematics (lane s: sample s), models and payload fractions.
    template<int N>
    struct Workspace
    {
      Workspace(const Lemma3Models & m, const Bodies & bodies)
      : lo(*m.true_lo)
      , q(N), v(N)
      , lo_chain(*m.true_lo, bodies.lo)
      {
        // constructed in place: copying a Data would instantiate its joint variants' copies (a minute of compile)
        if (m.estimate && !sharesKinematics(*m.true_lo, *m.estimate))
          est.emplace(*m.estimate);
        if (m.gamma && m.gamma != m.estimate && !sharesKinematics(*m.true_lo, *m.gamma))
          gam.emplace(*m.gamma);
        if (m.estimate)
          est_chain.emplace(*m.estimate, bodies.estimate);
        if (m.gamma && m.gamma != m.estimate)
          gam_chain.emplace(*m.gamma, bodies.gamma);
        if (!m.estimate) // Lambda_hat = c I and Gamma_hat = 0 are every block's: written once
          for (int i = 0; i < N; ++i)
            for (int j = 0; j < N; ++j)
              std::fill(std::begin(block.Lh[i][j]), std::end(block.Lh[i][j]), i == j ? m.c : 0.);
        if (!m.gamma)
          for (auto & row : block.Gh)
            std::fill(std::begin(row), std::end(row), 0.);
      }

      pinocchio::Data lo;
      std::optional<pinocchio::Data> est, gam; // the estimate's and the gamma model's, only where not true_lo's
      Eigen::VectorXd q, v;
      Chain<N> lo_chain;
      std::optional<Chain<N>> est_chain, gam_chain;
      KinematicsBlock<N, BLOCK> lo_block{}, est_block{}, gam_block{}; // zeros: lanes no sample has filled yet
      Block<N, BLOCK> block;
      double t[BLOCK] = {};
    };

    /// computeJointJacobians of `model` at q into `data` and, with v, into lane s of `block`.
    template<int N>
    void jointJacobians(const pinocchio::Model & model, const Eigen::VectorXd & q, const Eigen::VectorXd & v, int s,
                        pinocchio::Data & data, KinematicsBlock<N, BLOCK> & block)
    {
      const Eigen::Ref<const Eigen::VectorXd> qr(q); // the type libpinocchio instantiates it for
      pinocchio::computeJointJacobians(model, data, qr);
      block.set(s, data, v);
    }

    /// Sample k (row k of Q, V, t) into lane s of the workspace: its kinematics (true_lo's, and the
    /// estimate's and gamma model's where they are their own) and its payload fraction.
    template<int N>
    void loadSample(const Lemma3Models & m, const Eigen::Ref<const RowMatrixXd> & Q,
                    const Eigen::Ref<const RowMatrixXd> & V, const Eigen::Ref<const Eigen::VectorXd> & t,
                    Eigen::Index k, int s, Workspace<N> & ws)
    {
      ws.q = Q.row(k).transpose();
      ws.v = V.row(k).transpose();
      jointJacobians(*m.true_lo, ws.q, ws.v, s, ws.lo, ws.lo_block);
      if (ws.est)
        jointJacobians(*m.estimate, ws.q, ws.v, s, *ws.est, ws.est_block);
      if (ws.gam)
        jointJacobians(*m.gamma, ws.q, ws.v, s, *ws.gam, ws.gam_block);
      ws.t[s] = m.true_hi ? t(k) : 0.;
    }

    /// Lambda, Gamma (true, at the lanes' payload fractions ws.t) and Lambda_hat, Gamma_hat of every
    /// lane into ws.block (robust/sweep.py UncertainSet.true_model, robust/uncertain_models.py);
    /// Gamma = rnea(q, v, 0). One kinematic pass serves every model that shares true_lo's kinematics.
    /// Without an estimate or gamma model, Lambda_hat = c I and Gamma_hat = 0 stay as the Workspace wrote them.
    template<int N>
    void blockModels(const Lemma3Models & m, const Bodies & bodies, bool portable, Workspace<N> & ws)
    {
      auto & b = ws.block;
      onCopy(portable, [&](auto copy)
      {
        copy.velocities(ws.lo_chain, ws.lo_block);
        if (ws.est)
          copy.velocities(*ws.est_chain, ws.est_block);
        if (ws.gam)
          copy.velocities(*ws.gam_chain, ws.gam_block);
        copy.passes(ws.lo_chain, int(bodies.payload), bodies.dP, ws.t, ws.lo_block, &b.L, b.G);
        if (m.estimate)
          copy.passes(*ws.est_chain, 0, bodies.dP, ws.t, ws.est ? ws.est_block : ws.lo_block, &b.Lh, b.Gh);
        if (m.gamma && m.gamma != m.estimate) // Gamma_hat alone
          copy.passes(*ws.gam_chain, 0, bodies.dP, ws.t, ws.gam ? ws.gam_block : ws.lo_block,
                      static_cast<decltype(&b.L)>(nullptr), b.Gh);
      });
    }

    /// Samples [begin, end) into their columns of out and their status, with this thread's own
    /// workspace, BLOCK samples at a time: each sample's kinematics (a sample that throws gets
    /// LEMMA3_FAILED), then the block's models and terms together (a Lambda not positive definite:
    /// LEMMA3_NOT_SPD). The lanes of failed samples and those past `end` hold whatever kinematics they
    /// held before; their terms are read by no one. Failed samples get NaN terms.
    template<int N>
    void rows(
      const Lemma3Models & m, const Bodies & bodies, const Eigen::Ref<const RowMatrixXd> & Q,
      const Eigen::Ref<const RowMatrixXd> & V, const Eigen::Ref<const Eigen::VectorXd> & t, bool eigenvalues,
      bool portable, Eigen::Index begin, Eigen::Index end, RowMatrixXd & out, Eigen::VectorXi & status)
    {
      Workspace<N> ws(m, bodies);
      constexpr double nan = std::numeric_limits<double>::quiet_NaN();
      double r[LEMMA3_TERM_COUNT][BLOCK]; // NaN once: rows blockTerms writes it writes in every block
      for (auto & row : r)
        std::fill(std::begin(row), std::end(row), nan);
      for (Eigen::Index k0 = begin; k0 < end; k0 += BLOCK)
      {
        const int lanes = int(std::min<Eigen::Index>(BLOCK, end - k0));
        for (int s = 0; s < lanes; ++s)
          try
          {
            loadSample(m, Q, V, t, k0 + s, s, ws);
          }
          catch (...)
          {
            status[k0 + s] = LEMMA3_FAILED;
          }
        blockModels(m, bodies, portable, ws);
        onCopy(portable, [&](auto copy) { copy.terms(ws.block, eigenvalues, r); });
        for (int s = 0; s < lanes; ++s)
        {
          const Eigen::Index k = k0 + s;
          if (status[k] == 0 && !ws.block.spd[s])
            status[k] = LEMMA3_NOT_SPD;
          for (int j = 0; j < LEMMA3_TERM_COUNT; ++j)
            out(j, k) = status[k] ? nan : r[j][s];
        }
      }
    }
  } // namespace

  bool lemma3Avx2()
  {
#if COOP_PIN_LEMMA3_AVX2
    static const bool avx2 = (__builtin_cpu_init(), __builtin_cpu_supports("avx2"));
    return avx2;
#else
    return false;
#endif
  }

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
      payload = {j, lo.inertias[j], hi.inertias[j]};
    }
    return payload;
  }

  namespace
  {
    /// Whether a joint of this Pinocchio short name turns or slides about one axis fixed in its
    /// body (revolute or prismatic, aligned or not, bounded: nq = nv = 1).
    bool oneAxis(const std::string & shortname)
    {
      for (const char * kind : {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
                                "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"})
        if (shortname == kind)
          return true;
      return false;
    }

    /// The Bodies of `models` after lemma3Terms' checks of the models and of Q, V, t.
    Bodies checkedBodies(const Lemma3Models & models, const Eigen::Ref<const RowMatrixXd> & Q,
                         const Eigen::Ref<const RowMatrixXd> & V, const Eigen::Ref<const Eigen::VectorXd> & t)
    {
      const Eigen::Index B = Q.rows(), n = Q.cols();
      if (!models.true_lo || n < LEMMA3_MIN_NV || n > LEMMA3_MAX_NV || V.rows() != B || V.cols() != n
          || (models.true_hi && t.size() != B))
        throw std::invalid_argument("coop_pin: lemma3Terms: no true model, nv not in [LEMMA3_MIN_NV, "
                                    "LEMMA3_MAX_NV], or Q, V, t disagree");
      for (const pinocchio::Model * m : {models.true_lo, models.true_hi, models.estimate, models.gamma})
        if (m && (m->nq != n || m->nv != n))
          throw std::invalid_argument("coop_pin: lemma3Terms: a model's nq, nv differ from the columns of Q");
      for (const pinocchio::Model * m : {models.true_lo, models.estimate, models.gamma})
      {
        if (m && !m->mimicking_joints.empty())
          throw std::invalid_argument("coop_pin: lemma3Terms: a model has mimic joints (the kernel's passes take none)");
        for (pinocchio::JointIndex j = 1; m && j < pinocchio::JointIndex(m->njoints); ++j)
          if (!oneAxis(m->joints[j].shortname()))
            throw std::invalid_argument("coop_pin: lemma3Terms: joint " + std::to_string(j) + " is a "
                                        + m->joints[j].shortname() + " (the kernel's passes take revolute and "
                                        "prismatic joints, whose world columns J_c move as ov x J_c, no joint bias)");
      }
      return Bodies(models, models.true_hi ? lemma3Payload(*models.true_lo, *models.true_hi) : Lemma3Payload{});
    }

    /// lemma3Models for arms of N joints, BLOCK samples at a time as rows() computes them.
    template<int N>
    void modelRows(const Lemma3Models & m, const Bodies & bodies, const Eigen::Ref<const RowMatrixXd> & Q,
                   const Eigen::Ref<const RowMatrixXd> & V, const Eigen::Ref<const Eigen::VectorXd> & t,
                   RowMatrixXd & L, RowMatrixXd & G, RowMatrixXd & Lh, RowMatrixXd & Gh)
    {
      Workspace<N> ws(m, bodies);
      const Eigen::Index B = Q.rows();
      L.resize(B, N * N);
      G.resize(B, N);
      Lh.resize(B, N * N);
      Gh.resize(B, N);
      for (Eigen::Index k0 = 0; k0 < B; k0 += BLOCK)
      {
        const int lanes = int(std::min<Eigen::Index>(BLOCK, B - k0));
        for (int s = 0; s < lanes; ++s)
          loadSample(m, Q, V, t, k0 + s, s, ws);
        blockModels(m, bodies, false, ws);
        for (int s = 0; s < lanes; ++s)
          for (int i = 0; i < N; ++i)
          {
            for (int j = 0; j < N; ++j)
            {
              L(k0 + s, N * i + j) = ws.block.L[i][j][s];
              Lh(k0 + s, N * i + j) = ws.block.Lh[i][j][s];
            }
            G(k0 + s, i) = ws.block.G[i][s];
            Gh(k0 + s, i) = ws.block.Gh[i][s];
          }
      }
    }
  } // namespace

  void lemma3Models(
    const Lemma3Models & models,
    const Eigen::Ref<const RowMatrixXd> & Q,
    const Eigen::Ref<const RowMatrixXd> & V,
    const Eigen::Ref<const Eigen::VectorXd> & t,
    RowMatrixXd & inertia,
    RowMatrixXd & bias,
    RowMatrixXd & estimate_inertia,
    RowMatrixXd & estimate_bias)
  {
    const Bodies bodies = checkedBodies(models, Q, V, t);
    if (Q.cols() == 7)
      modelRows<7>(models, bodies, Q, V, t, inertia, bias, estimate_inertia, estimate_bias);
    else
      modelRows<6>(models, bodies, Q, V, t, inertia, bias, estimate_inertia, estimate_bias);
  }

  double lemma3Floor(const pinocchio::Model & model, const Eigen::Ref<const RowMatrixXd> & Q,
                     const Eigen::Ref<const RowMatrixXd> & V)
  {
    if (Q.cols() != model.nv || V.cols() != model.nv || V.rows() != Q.rows() || model.nq != model.nv)
      throw std::invalid_argument("coop_pin: lemma3Floor: Q, V are not B x nv");
    pinocchio::Data data(model);
    Eigen::VectorXd q(model.nv), v(model.nv), zero = Eigen::VectorXd::Zero(model.nv);
    double sum = 0.;
    for (Eigen::Index k = 0; k < Q.rows(); ++k)
    {
      q = Q.row(k).transpose();
      v = V.row(k).transpose();
      const Eigen::Ref<const Eigen::VectorXd> qr(q), vr(v), ar(zero); // the types libpinocchio instantiates
      sum += pinocchio::crba(model, data, qr, pinocchio::Convention::LOCAL)(0, 0);
      sum += pinocchio::rnea(model, data, qr, vr, ar)(0);
    }
    return sum;
  }

  void lemma3Terms(
    const Lemma3Models & models,
    const Eigen::Ref<const RowMatrixXd> & Q,
    const Eigen::Ref<const RowMatrixXd> & V,
    const Eigen::Ref<const Eigen::VectorXd> & t,
    int threads,
    RowMatrixXd & out,
    Eigen::VectorXi & status,
    bool eigenvalues,
    bool portable)
  {
    const Bodies bodies = checkedBodies(models, Q, V, t);
    const Eigen::Index B = Q.rows(), n = Q.cols();
    out.resize(LEMMA3_TERM_COUNT, B);
    status = Eigen::VectorXi::Zero(B);
    const auto fail = [&](Eigen::Index begin, Eigen::Index end)
    {
      status.segment(begin, end - begin).setConstant(LEMMA3_FAILED);
      out.middleCols(begin, end - begin).setConstant(std::numeric_limits<double>::quiet_NaN());
    };
    if (n == 7)
      detail::parallelRows(
        B, threads, [&](Eigen::Index begin, Eigen::Index end) { rows<7>(models, bodies, Q, V, t, eigenvalues, portable, begin, end, out, status); },
        fail);
    else
      detail::parallelRows(
        B, threads, [&](Eigen::Index begin, Eigen::Index end) { rows<6>(models, bodies, Q, V, t, eigenvalues, portable, begin, end, out, status); },
        fail);
  }
} // namespace coop_pin
