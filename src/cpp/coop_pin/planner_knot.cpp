// One knot of the planner (planner_knot.hpp); follows coop_pin/optimal/costs.py term by term.
#include "coop_pin/planner_knot.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <iterator>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace coop_pin
{
  namespace
  {
    using CRef = Eigen::Ref<const Eigen::VectorXd>;

    /// costs.py's term names, in the order of KnotTermKind.
    const char * const TERM_NAMES[] = {"object_pose", "object_twist", "torque", "internal_wrench", "grasp_wrench",
                                       "closure",     "joint_limits", "regularization", "regularity"};

    /// A term whose Jacobian is an identity on some columns (added on the diagonal, not a dense row).
    bool identityJacobian(KnotTermKind kind)
    {
      return kind == KnotTermKind::torque || kind == KnotTermKind::joint_limits || kind == KnotTermKind::regularization;
    }

    /// What the terms read at one knot: the solve's EE placements (data.oMf), Jacobians (ws.J),
    /// wrenches, and the object pose and grasp vectors from arm 1 (knot.py Knot).
    struct KnotState
    {
      const pinocchio::Data & data;
      const ChainConstants & chain;
      const GaussWorkspace & ws;
      const DerivativesWorkspace & dws;
      const GaussResult & values;
      const CRef & x;
      const CRef & u;
      Eigen::Index nv;
      bool derivatives;
      const RowMatrixXd & h_dx; ///< 6N x 3 nv, valid with derivatives

      const pinocchio::SE3 & ee(std::size_t i) const { return data.oMf[chain.ee_frames[i]]; }
      Eigen::Index col(std::size_t i) const { return chain.offset[i]; }
      Eigen::Index n(std::size_t i) const { return chain.nv[i]; }
      /// h stacked [f_1; t_1; ...] (6N): the 6 x N column-major matrix's memory.
      Eigen::Map<const Eigen::VectorXd> h() const
      {
        return Eigen::Map<const Eigen::VectorXd>(values.h.data(), 6 * Eigen::Index(chain.arms()));
      }
    };

    /// e = log3(R_d^T R) and, into Je, de/d theta = Jlog3(E) R^T (costs.py _rotation_error).
    Eigen::Vector3d rotationError(const Eigen::Matrix3d & R_d, const Eigen::Matrix3d & R, Eigen::Matrix3d * Je)
    {
      const Eigen::Matrix3d E = R_d.transpose() * R;
      if (Je)
      {
        Eigen::Matrix3d Jlog;
        pinocchio::Jlog3(E, Jlog);
        *Je = Jlog * R.transpose();
      }
      return pinocchio::log3(E);
    }

    /// d p_o / d q_1 = J_1v + S(r_1) J_1w (3 x n_1), arm 1's columns (Knot.object_position_jacobian), into w.dp_o.
    void objectPositionJacobian(const KnotState & k, KnotWorkspace & w)
    {
      const Matrix6x & J1 = k.ws.J[0];
      w.dp_o = J1.topRows<3>();
      w.dp_o.noalias() += pinocchio::skew(w.r_grasp[0]) * J1.bottomRows<3>();
    }

    void objectPose(const KnotState & k, const KnotTerm & t, KnotWorkspace & w)
    {
      Eigen::Matrix3d Je;
      auto r = w.r.segment<6>(t.row);
      r.head<3>() = w.wMo.translation() - t.pose.translation();
      r.tail<3>() = rotationError(t.pose.rotation(), w.wMo.rotation(), k.derivatives ? &Je : nullptr);
      if (!k.derivatives)
        return;
      auto R = w.R.middleRows<6>(t.dense_row);
      const Eigen::Index o = k.col(0), n = k.n(0);
      R.block(0, o, 3, n) = w.dp_o;
      R.block(3, o, 3, n).noalias() = Je * k.ws.J[0].bottomRows<3>();
    }

    /// t_o = [v_1 + r_1 x w_1; w_1] from arm 1 (Knot.object_twist); its partials are the object
    /// frame's (the frame at the COM on EE 1, derivatives.hpp FramePartials).
    void objectTwist(const KnotState & k, const KnotTerm & t, KnotWorkspace & w)
    {
      const Vector6 t1 = k.ws.J[0] * k.x.segment(k.nv + k.col(0), k.n(0));
      auto r = w.r.segment<6>(t.row);
      r.head<3>() = t1.head<3>() + w.r_grasp[0].cross(t1.tail<3>()) - t.target.head<3>();
      r.tail<3>() = t1.tail<3>() - t.target.tail<3>();
      if (!k.derivatives)
        return;
      const FramePartials & obj = k.dws.frames[k.chain.arms()];
      auto R = w.R.middleRows<6>(t.dense_row);
      R.middleCols(k.col(0), k.n(0)) = obj.dvel_dq;
      R.middleCols(k.nv + k.col(0), k.n(0)) = obj.dvel_dv;
    }

    /// The grasp matrix G (2.45), G^+ = G^T (G G^T)^-1 (model/grasp.py grasp_pinv) and P = I - G^+ G.
    void graspProjection(std::size_t N, KnotWorkspace & w)
    {
      w.G.setZero();
      for (std::size_t i = 0; i < N; ++i)
      {
        const Eigen::Index c = 6 * Eigen::Index(i);
        w.G.block<3, 3>(0, c).setIdentity();
        w.G.block<3, 3>(3, c) = pinocchio::skew(w.r_grasp[i]);
        w.G.block<3, 3>(3, c + 3).setIdentity();
      }
      Matrix6 GGt_inv;
      if (detail::inverseSpd(w.G * w.G.transpose(), GGt_inv))
        w.Gp.noalias() = w.G.transpose() * GGt_inv;
      else // G G^T is positive definite (N I in its top-left block) for finite grasp vectors
        w.Gp.setConstant(std::numeric_limits<double>::quiet_NaN());
      w.P.setIdentity();
      w.P.noalias() -= w.Gp * w.G;
    }

    /// P h and its partials: P dh/dx + d(P h)/d theta_o J_1w, with dP = -(X + X^T),
    /// X = G^+ dG P and dG_a = [[0, 0], [S(e_a x r_i), 0]] per block (costs.py InternalWrench).
    void internalWrench(const KnotState & k, const KnotTerm & t, KnotWorkspace & w)
    {
      const std::size_t N = k.chain.arms();
      const Eigen::Index m = 6 * Eigen::Index(N);
      graspProjection(N, w);
      const auto h = k.h();
      w.r.segment(t.row, m).noalias() = w.P * h;
      if (!k.derivatives)
        return;
      auto R = w.R.middleRows(t.dense_row, m);
      R.noalias() = w.P * k.h_dx;
      const auto Ph = w.r.segment(t.row, m); // P h, written above
      const Vector6 Gpt_h = w.Gp.transpose() * h;
      for (int a = 0; a < 3; ++a)
      {
        for (std::size_t i = 0; i < N; ++i) // only these blocks of w.dG are ever written: the rest stays 0
          w.dG.block<3, 3>(3, 6 * Eigen::Index(i)) = pinocchio::skew(Eigen::Vector3d::Unit(a).cross(w.r_grasp[i]));
        const Vector6 dG_Ph = w.dG * Ph;
        w.dGt_h.noalias() = w.dG.transpose() * Gpt_h;
        w.dPh.col(a).noalias() = -(w.Gp * dG_Ph);
        w.dPh.col(a).noalias() -= w.P.transpose() * w.dGt_h;
      }
      R.middleCols(k.col(0), k.n(0)).noalias() += w.dPh * k.ws.J[0].bottomRows<3>();
    }

    /// [R_i^T f_i; R_i^T t_i] per arm and R_i^T dh_i + [R_i^T S(f_i) J_iw; R_i^T S(t_i) J_iw] (GraspWrenchBox).
    void graspWrench(const KnotState & k, const KnotTerm & t, KnotWorkspace & w)
    {
      const auto h = k.h();
      for (std::size_t i = 0; i < k.chain.arms(); ++i)
      {
        const Eigen::Index s = 6 * Eigen::Index(i);
        const Eigen::Matrix3d RT = k.ee(i).rotation().transpose();
        const Eigen::Vector3d f = h.segment<3>(s), tq = h.segment<3>(s + 3);
        w.r.segment<3>(t.row + s) = RT * f;
        w.r.segment<3>(t.row + s + 3) = RT * tq;
        if (!k.derivatives)
          continue;
        auto R = w.R.middleRows<6>(t.dense_row + s);
        R.topRows<3>().noalias() = RT * k.h_dx.middleRows<3>(s);
        R.bottomRows<3>().noalias() = RT * k.h_dx.middleRows<3>(s + 3);
        const auto Jw = k.ws.J[i].bottomRows<3>();
        R.block(0, k.col(i), 3, k.n(i)).noalias() += (RT * pinocchio::skew(f)) * Jw;
        R.block(3, k.col(i), 3, k.n(i)).noalias() += (RT * pinocchio::skew(tq)) * Jw;
      }
    }

    /// Arms 2..N against their grasp on arm 1's object pose, [p_i - p_i^d; log3(R_i^d^T R_i)] (ClosureDrift).
    void closure(const KnotState & k, const KnotTerm & t, KnotWorkspace & w)
    {
      const Eigen::Index o1 = k.col(0), n1 = k.n(0);
      const auto Jw1 = k.ws.J[0].bottomRows<3>();
      for (std::size_t i = 1; i < k.chain.arms(); ++i)
      {
        const Eigen::Index s = 6 * Eigen::Index(i - 1);
        const pinocchio::SE3 target = w.wMo * k.chain.grasps[i];
        Eigen::Matrix3d Je;
        w.r.segment<3>(t.row + s) = k.ee(i).translation() - target.translation();
        w.r.segment<3>(t.row + s + 3) =
          rotationError(target.rotation(), k.ee(i).rotation(), k.derivatives ? &Je : nullptr);
        if (!k.derivatives)
          continue;
        auto R = w.R.middleRows<6>(t.dense_row + s);
        const Eigen::Index o = k.col(i), n = k.n(i);
        R.block(0, o1, 3, n1) = -w.dp_o; // d r_i = -S(r_i) d theta_o
        R.block(0, o1, 3, n1).noalias() += pinocchio::skew(w.r_grasp[i]) * Jw1;
        R.block(0, o, 3, n) = k.ws.J[i].topRows<3>();
        R.block(3, o, 3, n).noalias() = Je * k.ws.J[i].bottomRows<3>();
        R.block(3, o1, 3, n1).noalias() = -Je * Jw1;
      }
    }

    /// d sigma / d q_j = u^T (dJ/dq_j) v for the smallest singular triplet (sigma, u, v) of arm i's
    /// EE Jacobian (world axes at the EE origin p): with world Jacobian columns S_k = [v_k; w_k]
    /// (data.J), column k of J is [v_k + w_k x p; w_k]; dS_k/dq_j = [w_j x v_k + v_j x w_k; w_j x w_k]
    /// where joint j strictly supports k, else 0, and dp/dq_j = J_jv.
    double regularityPartial(const KnotState & k, std::size_t i, Eigen::Index j, const Vector6 & u,
                             const Eigen::VectorXd & v)
    {
      const Eigen::Index o = k.col(i);
      const Matrix6x & J = k.ws.J[i];
      const Eigen::Vector3d p = k.ee(i).translation(), lin_j = J.col(j).head<3>();
      const Eigen::Vector3d vj = k.data.J.col(o + j).head<3>(), wj = k.data.J.col(o + j).tail<3>();
      double d = 0.;
      for (Eigen::Index c = 0; c < k.n(i); ++c)
      {
        const Eigen::Vector3d wc = J.col(c).tail<3>();
        Eigen::Vector3d dlin = wc.cross(lin_j), dw = Eigen::Vector3d::Zero();
        if (k.dws.supports[i](j, c) != 0.)
        {
          const Eigen::Vector3d vc = k.data.J.col(o + c).head<3>();
          dw = wj.cross(wc);
          dlin += wj.cross(vc) + vj.cross(wc) + dw.cross(p);
        }
        d += (u.head<3>().dot(dlin) + u.tail<3>().dot(dw)) * v(c);
      }
      return d;
    }

    /// The smallest singular triplet (sigma, u, v) of the 6 x n matrix J, J v = sigma u, from the
    /// smallest eigenpair of its Gram matrix C: J J^T (n >= 6; v = J^T u / sigma) or J^T J (n < 6;
    /// u = J v / sigma), the vectors only with `vectors`. sigma^2 is exact to round-off relative to
    /// sigma_max^2.
    template<typename Gram>
    double smallestSingular(const Matrix6x & J, const Gram & C, bool vectors, Vector6 & u, Eigen::VectorXd & v)
    {
      const Eigen::SelfAdjointEigenSolver<Gram> eig(C, vectors ? Eigen::ComputeEigenvectors : Eigen::EigenvaluesOnly);
      const double sigma = std::sqrt(std::max(eig.eigenvalues()(0), 0.));
      if (!vectors)
        return sigma;
      if constexpr (Gram::RowsAtCompileTime == 6) // J J^T
      {
        u = eig.eigenvectors().col(0);
        v.noalias() = J.transpose() * u / sigma;
      }
      else // J^T J
      {
        v = eig.eigenvectors().col(0);
        u.noalias() = J * v / sigma;
      }
      return sigma;
    }

    /// True where sigma_min(J) > margin > 0 is proven by a Cholesky factorization of C - margin^2 I,
    /// C the Gram matrix of smallestSingular: a barrier above the margin is then inactive, its cost
    /// and derivatives zero whatever sigma_min is.
    template<typename Gram>
    bool clearOfMargin(Gram C, double margin)
    {
      if (!(margin > 0.))
        return false;
      C.diagonal().array() -= margin * margin;
      return Eigen::LLT<Gram>(C).info() == Eigen::Success;
    }

    /// Arm i's row of Regularity from the Gram matrix C of its Jacobian (smallestSingular).
    template<typename Gram>
    void regularityRow(const KnotState & k, const KnotTerm & t, std::size_t i, const Gram & C, KnotWorkspace & w)
    {
      const Eigen::Index row = t.row + Eigen::Index(i);
      w.clear[std::size_t(row)] = clearOfMargin(C, t.lower(Eigen::Index(i)));
      if (w.clear[std::size_t(row)])
      {
        w.r(row) = std::numeric_limits<double>::quiet_NaN();
        return;
      }
      w.r(row) = smallestSingular(k.ws.J[i], C, k.derivatives, w.u_sigma, w.v_sigma);
      if (!k.derivatives)
        return;
      for (Eigen::Index j = 0; j < k.n(i); ++j)
        w.R(t.dense_row + Eigen::Index(i), k.col(i) + j) = regularityPartial(k, i, j, w.u_sigma, w.v_sigma);
    }

    /// sigma_min(J_i) per arm (Regularity) and, with derivatives, its analytic partials; an arm
    /// clear of the barrier's margin (clearOfMargin) is flagged in w.clear instead, its residual
    /// left NaN (not computed: activation() gives it zero cost and derivatives).
    void regularity(const KnotState & k, const KnotTerm & t, KnotWorkspace & w)
    {
      for (std::size_t i = 0; i < k.chain.arms(); ++i)
      {
        const Matrix6x & J = k.ws.J[i];
        if (J.cols() >= 6)
          regularityRow(k, t, i, Matrix6(J * J.transpose()), w);
        else
          regularityRow(k, t, i, Eigen::MatrixXd(J.transpose() * J), w);
      }
    }

    /// The residual of term t (and its dense Jacobian rows) into w.r (and w.R).
    void residual(const KnotState & k, const KnotTerm & t, KnotWorkspace & w)
    {
      switch (t.kind)
      {
      case KnotTermKind::object_pose:
        return objectPose(k, t, w);
      case KnotTermKind::object_twist:
        return objectTwist(k, t, w);
      case KnotTermKind::torque:
        w.r.segment(t.row, k.nv) = k.u;
        return;
      case KnotTermKind::internal_wrench:
        return internalWrench(k, t, w);
      case KnotTermKind::grasp_wrench:
        return graspWrench(k, t, w);
      case KnotTermKind::closure:
        return closure(k, t, w);
      case KnotTermKind::joint_limits:
        w.r.segment(t.row, 2 * k.nv) = k.x;
        return;
      case KnotTermKind::regularization:
        w.r.segment(t.row, 2 * k.nv) = k.x - t.target;
        return;
      case KnotTermKind::regularity:
        return regularity(k, t, w);
      }
    }

    /// weight * a(r) of term t, and weight * A' and weight * diag(A'') into w.g, w.H: Crocoddyl's
    /// ActivationModelWeightedQuad, or the barrier costs.WeightedBarrier
    /// (a = 1/2 |w o min(r - lb, 0)|^2 + 1/2 |w o max(r - ub, 0)|^2, A' = w o w o (those two),
    /// A''_jj = w_j^2 where r_j <= lb_j or r_j >= ub_j, else 0: the Gauss-Newton Hessian, where
    /// Crocoddyl's ActivationModelWeightedQuadraticBarrier takes w_j).
    double activation(const KnotTerm & t, KnotWorkspace & w)
    {
      const Eigen::Index m = t.weights.size();
      const auto r = w.r.segment(t.row, m);
      auto g = w.g.segment(t.row, m), H = w.H.segment(t.row, m);
      if (!t.barrier)
      {
        g = t.weights.cwiseProduct(r);
        const double a = 0.5 * r.dot(g);
        g *= t.weight;
        H = t.weight * t.weights;
        return t.weight * a;
      }
      double a = 0.;
      for (Eigen::Index j = 0; j < m; ++j)
      {
        if (t.kind == KnotTermKind::regularity && w.clear[std::size_t(t.row + j)])
        {
          g(j) = H(j) = 0.;
          continue;
        }
        const double below = r(j) - t.lower(j), above = r(j) - t.upper(j);
        const double lo = std::min(below, 0.) * t.weights(j), hi = std::max(above, 0.) * t.weights(j);
        a += lo * lo + hi * hi;
        g(j) = t.weight * (lo + hi) * t.weights(j);
        H(j) = t.weight * t.weights(j) * t.weights(j) * ((below <= 0. || above >= 0.) ? 1. : 0.);
      }
      return t.weight * 0.5 * a;
    }

    /// The gradient and Gauss-Newton Hessian over (q | v | u): R^T g and R^T diag(H) R of the
    /// dense rows (over (q | v) only where none of them reads u: their u columns are zero), then
    /// the identity Jacobians' g and H on their columns.
    void gaussNewton(const KnotCosts & costs, Eigen::Index nv, KnotWorkspace & w)
    {
      const Eigen::Index d = costs.dense_rows, c = costs.dense_control ? 3 * nv : 2 * nv;
      w.grad.setZero();
      w.hess.setZero();
      for (const KnotTerm & t : costs.terms)
      {
        const Eigen::Index m = t.weights.size();
        if (t.dense_row >= 0)
        {
          const auto R = w.R.block(t.dense_row, 0, m, c);
          w.grad.head(c).noalias() += R.transpose() * w.g.segment(t.row, m);
          w.HR.block(t.dense_row, 0, m, c) = w.H.segment(t.row, m).asDiagonal() * R;
          continue;
        }
        const Eigen::Index o = t.kind == KnotTermKind::torque ? 2 * nv : 0; // u or x
        w.grad.segment(o, m) += w.g.segment(t.row, m);
        w.hess.diagonal().segment(o, m) += w.H.segment(t.row, m);
      }
      if (d > 0)
        w.hess.topLeftCorner(c, c).noalias() += w.R.topLeftCorner(d, c).transpose() * w.HR.topLeftCorner(d, c);
    }

    /// Every term's residual and activation at the state k: the cost (w.r, w.g, w.H, w.R written).
    double costTerms(const KnotState & k, const KnotCosts & costs, KnotWorkspace & w)
    {
      const std::size_t N = k.chain.arms();
      w.wMo = k.ee(0) * k.chain.grasps[0].inverse();
      for (std::size_t i = 0; i < N; ++i)
        w.r_grasp[i] = w.wMo.rotation() * k.chain.grasps[i].translation(); // (2.30)
      if (w.r.size() != costs.rows)
      {
        w.r.resize(costs.rows);
        w.g.resize(costs.rows);
        w.H.resize(costs.rows);
        w.clear.assign(std::size_t(costs.rows), 0);
      }
      if (k.derivatives)
      {
        w.R.setZero(costs.dense_rows, 3 * k.nv);
        w.HR.resize(costs.dense_rows, 3 * k.nv);
        objectPositionJacobian(k, w);
      }
      double cost = 0.;
      for (const KnotTerm & t : costs.terms)
      {
        residual(k, t, w);
        cost += activation(t, w);
      }
      return cost;
    }

    /// Writes the knot's arrays: xout, and with derivatives Fx, Fu, Lx, Lu, Lxx, Lxu, Luu.
    void writeOutput(const KnotCosts & costs, const KnotState & k, const DerivativesResult & dres,
                     const KnotWorkspace & w, const KnotOutput & out)
    {
      const Eigen::Index nv = k.nv;
      Eigen::Map<Eigen::VectorXd> xout(out.xout, nv);
      if (costs.terminal)
        xout.setZero();
      else
        xout = k.values.ddq;
      if (!k.derivatives)
        return;
      if (!costs.terminal)
      {
        Eigen::Map<Eigen::MatrixXd>(out.Fx, nv, 2 * nv) = dres.ddq_dx.leftCols(2 * nv);
        Eigen::Map<Eigen::MatrixXd>(out.Fu, nv, nv) = dres.ddq_dx.rightCols(nv);
      }
      Eigen::Map<Eigen::VectorXd>(out.Lx, 2 * nv) = w.grad.head(2 * nv);
      Eigen::Map<Eigen::VectorXd>(out.Lu, nv) = w.grad.tail(nv);
      Eigen::Map<Eigen::MatrixXd>(out.Lxx, 2 * nv, 2 * nv) = w.hess.topLeftCorner(2 * nv, 2 * nv);
      Eigen::Map<Eigen::MatrixXd>(out.Lxu, 2 * nv, nv) = w.hess.topRightCorner(2 * nv, nv);
      Eigen::Map<Eigen::MatrixXd>(out.Luu, nv, nv) = w.hess.bottomRightCorner(nv, nv);
    }
  } // namespace

  bool knotTermKind(const std::string & name, KnotTermKind & kind)
  {
    for (std::size_t j = 0; j < std::size(TERM_NAMES); ++j)
      if (name == TERM_NAMES[j])
      {
        kind = static_cast<KnotTermKind>(j);
        return true;
      }
    return false;
  }

  Eigen::Index knotTermRows(KnotTermKind kind, Eigen::Index nv, Eigen::Index N)
  {
    switch (kind)
    {
    case KnotTermKind::object_pose:
    case KnotTermKind::object_twist:
      return 6;
    case KnotTermKind::torque:
      return nv;
    case KnotTermKind::internal_wrench:
    case KnotTermKind::grasp_wrench:
      return 6 * N;
    case KnotTermKind::closure:
      return 6 * (N - 1);
    case KnotTermKind::joint_limits:
    case KnotTermKind::regularization:
      return 2 * nv;
    case KnotTermKind::regularity:
      return N;
    }
    return 0;
  }

  Eigen::Index knotTargetSize(KnotTermKind kind, Eigen::Index nv)
  {
    switch (kind)
    {
    case KnotTermKind::object_pose:
      return 16;
    case KnotTermKind::object_twist:
      return 6;
    case KnotTermKind::regularization:
      return 2 * nv;
    default:
      return 0;
    }
  }

  bool knotTermReadsControl(KnotTermKind kind)
  {
    return kind == KnotTermKind::torque || kind == KnotTermKind::internal_wrench || kind == KnotTermKind::grasp_wrench;
  }

  void layoutKnotCosts(KnotCosts & costs)
  {
    costs.rows = costs.dense_rows = 0;
    costs.dense_control = false;
    for (KnotTerm & t : costs.terms)
    {
      t.row = costs.rows;
      costs.rows += t.weights.size();
      t.dense_row = identityJacobian(t.kind) ? -1 : costs.dense_rows;
      if (t.dense_row < 0)
        continue;
      costs.dense_rows += t.weights.size();
      costs.dense_control = costs.dense_control || knotTermReadsControl(t.kind);
    }
  }

  KnotWorkspace::KnotWorkspace(const pinocchio::Model & model, const ChainConstants & chain)
  : zero_u(Eigen::VectorXd::Zero(model.nv))
  , grad(Eigen::VectorXd::Zero(3 * model.nv))
  , hess(Eigen::MatrixXd::Zero(3 * model.nv, 3 * model.nv))
  , P(Eigen::MatrixXd::Zero(6 * Eigen::Index(chain.arms()), 6 * Eigen::Index(chain.arms())))
  , Gp(Eigen::MatrixXd::Zero(6 * Eigen::Index(chain.arms()), 6))
  , G(Matrix6x::Zero(6, 6 * Eigen::Index(chain.arms())))
  , dPh(Eigen::MatrixXd::Zero(6 * Eigen::Index(chain.arms()), 3))
  , dG(Matrix6x::Zero(6, 6 * Eigen::Index(chain.arms())))
  , dGt_h(Eigen::VectorXd::Zero(6 * Eigen::Index(chain.arms())))
  , r_grasp(chain.arms(), Eigen::Vector3d::Zero())
  , dp_o(Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, chain.nv.at(0)))
  , u_sigma(Vector6::Zero())
  , v_sigma(Eigen::VectorXd::Zero(*std::max_element(chain.nv.begin(), chain.nv.end())))
  {
  }

  double plannerKnot(
    const pinocchio::Model & model,
    pinocchio::Data & data,
    const ChainConstants & chain,
    const KnotCosts & costs,
    const CRef & x,
    const CRef & u,
    bool derivatives,
    GaussWorkspace & ws,
    DerivativesWorkspace & dws,
    DerivativesResult & dres,
    KnotWorkspace & kws,
    const KnotOutput & out) noexcept
  {
    constexpr double not_decided = std::numeric_limits<double>::quiet_NaN();
    const Eigen::Index nv = model.nv;
    try
    {
      const auto q = x.head(nv), v = x.tail(nv);
      const CRef tau = costs.terminal ? CRef(kws.zero_u) : u;
      if (derivatives)
        gaussDerivatives(model, data, chain, costs.options, q, v, tau, ws, dws, dres);
      else
        gaussDynamics(model, data, chain, costs.options, q, v, tau, ws, dres.values);
      if (dres.values.status != 0)
        return not_decided;
      const KnotState k{data, chain, ws, dws, dres.values, x, tau, nv, derivatives, dres.h_dx};
      const double cost = costTerms(k, costs, kws);
      if (derivatives)
        gaussNewton(costs, nv, kws);
      writeOutput(costs, k, dres, kws, out);
      return cost;
    }
    catch (const std::exception &)
    {
      return not_decided;
    }
  }
} // namespace coop_pin
