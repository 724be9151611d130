// Exact partials of the Gauss dynamics (derivatives.hpp); follows coop_pin/dynamics/derivatives.py.
#include "coop_pin/derivatives.hpp"

#include <algorithm>

#include <Eigen/Cholesky>

#include "coop_pin/parallel_rows.hpp"

#include <pinocchio/algorithm/frames-derivatives.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics-derivatives.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>

namespace coop_pin
{
  namespace
  {
    using CRef = Eigen::Ref<const Eigen::VectorXd>;
    using Matrix3x = Eigen::Matrix<double, 3, Eigen::Dynamic>;
    constexpr pinocchio::ReferenceFrame LOCAL = pinocchio::LOCAL;

    Eigen::Matrix3d skew(const Eigen::Vector3d & a)
    {
      return pinocchio::skew(a);
    }

    /// One frame's twist and classical acceleration, world axes at its origin, and their partials
    /// (derivatives.py FrameTerms): Pinocchio's LOCAL partials rotated, dx_w/dq = R dx_l/dq - S(x_w) J_theta.
    struct FrameTerms
    {
      Vector6 vel, acc;
      Matrix6x dvel_dq, dvel_dv, dacc_dq, dacc_dv; ///< 6 x nv; dvel_dv is the frame Jacobian, world axes
      pinocchio::SE3 oMf;
    };

    /// [dq | dv | 0] of a term that does not depend on tau (rows x 3 nv).
    template<typename Mat>
    Mat columns(const Mat & dq, const Mat & dv)
    {
      const Eigen::Index n = dq.cols();
      Mat out = Mat::Zero(dq.rows(), 3 * n);
      out.leftCols(n) = dq;
      out.middleCols(n, n) = dv;
      return out;
    }

    void rotate(const Eigen::Matrix3d & R, const Matrix6x & dx, Matrix6x & out)
    {
      out.resize(6, dx.cols());
      out.topRows<3>().noalias() = R * dx.topRows<3>();
      out.bottomRows<3>().noalias() = R * dx.bottomRows<3>();
    }

    void frameTerms(
      const pinocchio::Model & model, pinocchio::Data & data, pinocchio::FrameIndex frame,
      DerivativesWorkspace & w, FrameTerms & out)
    {
      for (Matrix6x * m : {&w.vq, &w.aq, &w.av, &w.vv})
        m->setZero();
      // LOCAL: the acceleration partials w.r.t. ddq are the frame Jacobian, those of v w.r.t. v too
      pinocchio::getFrameAccelerationDerivatives(model, data, frame, LOCAL, w.vq, w.aq, w.av, w.vv);
      const Vector6 v_l = pinocchio::getFrameVelocity(model, data, frame, LOCAL).toVector();
      const Vector6 a_l = pinocchio::getFrameAcceleration(model, data, frame, LOCAL).toVector();
      const Eigen::Matrix3d Sv = skew(v_l.head<3>()), Sw = skew(v_l.tail<3>());
      Vector6 c_l; // classical acceleration, LOCAL axes
      c_l << a_l.head<3>() + v_l.tail<3>().cross(v_l.head<3>()), a_l.tail<3>();
      Matrix6x cq(6, model.nv), cv(6, model.nv);
      cq.topRows<3>() = w.aq.topRows<3>() + Sw * w.vq.topRows<3>() - Sv * w.vq.bottomRows<3>();
      cq.bottomRows<3>() = w.aq.bottomRows<3>();
      cv.topRows<3>() = w.av.topRows<3>() + Sw * w.vv.topRows<3>() - Sv * w.vv.bottomRows<3>();
      cv.bottomRows<3>() = w.av.bottomRows<3>();
      out.oMf = data.oMf[frame];
      const Eigen::Matrix3d R = out.oMf.rotation();
      const Matrix3x J_theta = R * w.vv.bottomRows<3>();
      out.vel << R * v_l.head<3>(), R * v_l.tail<3>();
      out.acc << R * c_l.head<3>(), R * c_l.tail<3>();
      rotate(R, w.vq, out.dvel_dq);
      rotate(R, w.vv, out.dvel_dv);
      rotate(R, cq, out.dacc_dq);
      rotate(R, cv, out.dacc_dv);
      out.dvel_dq.topRows<3>() -= skew(out.vel.head<3>()) * J_theta;
      out.dvel_dq.bottomRows<3>() -= skew(out.vel.tail<3>()) * J_theta;
      out.dacc_dq.topRows<3>() -= skew(out.acc.head<3>()) * J_theta;
      out.dacc_dq.bottomRows<3>() -= skew(out.acc.tail<3>()) * J_theta;
    }

    /// d(J_i^T h_i)/dq at fixed h_i (world axes at EE i), arm i's block (derivatives.py
    /// jacobian_transpose_derivative): [(S_j x S_k) . f_w]_{kj} - J_theta^T S(f) J_p.
    Eigen::MatrixXd jacobianTransposeDerivative(
      const pinocchio::Model & model, pinocchio::Data & data, const ChainConstants & chain, std::size_t i,
      const Vector6 & h, DerivativesWorkspace & w)
    {
      const pinocchio::FrameIndex frame = chain.ee_frames[i];
      const Eigen::Index o = chain.offset[i], n = chain.nv[i];
      w.Jw.setZero();
      pinocchio::getJointJacobian(model, data, model.frames[frame].parentJoint, pinocchio::WORLD, w.Jw);
      const Eigen::Vector3d f = h.head<3>(), t = h.tail<3>() + data.oMf[frame].translation().cross(f);
      Eigen::MatrixXd D(n, n);
      for (Eigen::Index k = 0; k < n; ++k)
        for (Eigen::Index j = 0; j < n; ++j)
        {
          if (w.supports[i](j, k) == 0.)
          {
            D(k, j) = 0.;
            continue;
          }
          const Eigen::Vector3d vj = w.Jw.col(o + j).head<3>(), wj = w.Jw.col(o + j).tail<3>();
          const Eigen::Vector3d vk = w.Jw.col(o + k).head<3>(), wk = w.Jw.col(o + k).tail<3>();
          D(k, j) = (wj.cross(vk) + vj.cross(wk)).dot(f) + wj.cross(wk).dot(t);
        }
      w.Jl.setZero();
      pinocchio::getFrameJacobian(model, data, frame, pinocchio::LOCAL_WORLD_ALIGNED, w.Jl);
      const auto Jl = w.Jl.middleCols(o, n);
      D.noalias() -= Jl.bottomRows<3>().transpose() * (skew(f) * Jl.topRows<3>());
      return D;
    }

    /// Partials of arm i's closure error e_i and its rate e_dot_i (derivatives.py closure_partials), 6 x 3nv.
    void closurePartials(
      const pinocchio::Model & model, pinocchio::Data & data, const ChainConstants & chain, std::size_t i,
      const FrameTerms & ee, const FrameTerms & obj, const Eigen::Vector3d & r, const Matrix3x & dr,
      const Matrix3x & dw, const Matrix3x & dth, DerivativesWorkspace & w, Matrix6x & de_rate, Matrix6x & de)
    {
      const Eigen::Index n = model.nv;
      const pinocchio::SE3 & g = chain.grasps[i];
      const pinocchio::SE3 wMd = obj.oMf * g, X = wMd.actInv(ee.oMf);
      w.Jl.setZero();
      pinocchio::getFrameJacobian(model, data, chain.ee_frames[i], LOCAL, w.Jl);
      Matrix6x J_rel = w.Jl;
      w.Jl.setZero();
      pinocchio::getFrameJacobian(model, data, chain.object_frame, LOCAL, w.Jl);
      J_rel.noalias() -= (X.inverse().toActionMatrix() * g.inverse().toActionMatrix()) * w.Jl;
      Matrix6 Jlog;
      pinocchio::Jlog6(X, Jlog);
      const Vector6 xi = pinocchio::log6(X).toVector();
      const Eigen::Matrix3d Rd = wMd.rotation();
      const Matrix6x dxi = Jlog * J_rel;
      de = Matrix6x::Zero(6, 3 * n);
      de.topLeftCorner(3, n) = Rd * dxi.topRows<3>();
      de.bottomLeftCorner(3, n) = Rd * dxi.bottomRows<3>();
      de.topRows<3>() -= skew(Rd * xi.head<3>()) * dth;
      de.bottomRows<3>() -= skew(Rd * xi.tail<3>()) * dth;
      de_rate = columns<Matrix6x>(ee.dvel_dq, ee.dvel_dv);
      const Matrix3x dv_o = columns<Matrix3x>(obj.dvel_dq.topRows<3>(), obj.dvel_dv.topRows<3>());
      de_rate.topRows<3>() -= dv_o - skew(r) * dw + skew(obj.vel.tail<3>()) * dr;
      de_rate.bottomRows<3>() -= dw;
    }

    /// dR/dx at the solution (derivatives.py residual_partials) into dws.r1, dws.r2, dws.r3; grasp vectors into r.
    void residualPartials(
      const pinocchio::Model & model, pinocchio::Data & data, const ChainConstants & chain, const GaussOptions & opt,
      const CRef & q, const CRef & v, const GaussResult & val, DerivativesWorkspace & w,
      std::vector<Eigen::Vector3d> & r)
    {
      const Eigen::Index n = model.nv;
      const std::size_t N = chain.arms();
      pinocchio::computeRNEADerivatives(model, data, q, v, val.ddq, w.dtau_dq, w.dtau_dv, w.dtau_da);
      w.r1.setZero();
      w.r1.leftCols(n) = w.dtau_dq;
      w.r1.middleCols(n, n) = w.dtau_dv;
      w.r1.rightCols(n).diagonal().setConstant(-1.);
      pinocchio::computeForwardKinematicsDerivatives(model, data, q, v, val.ddq);
      pinocchio::updateFramePlacements(model, data);
      for (std::size_t i = 0; i < N; ++i)
        w.r1.block(chain.offset[i], chain.offset[i], chain.nv[i], chain.nv[i]) -=
          jacobianTransposeDerivative(model, data, chain, i, val.h.col(i), w);
      std::vector<FrameTerms> ees(N);
      for (std::size_t i = 0; i < N; ++i)
        frameTerms(model, data, chain.ee_frames[i], w, ees[i]);
      FrameTerms obj;
      frameTerms(model, data, chain.object_frame, w, obj);
      const Eigen::Matrix3d R = obj.oMf.rotation(), Sw = skew(obj.vel.tail<3>());
      const Eigen::Vector3d w_o = obj.vel.tail<3>(), alpha = val.a_o.tail<3>();
      const Matrix3x dth = columns<Matrix3x>(obj.dvel_dv.bottomRows<3>(), Matrix3x::Zero(3, n));
      const Matrix3x dw = columns<Matrix3x>(obj.dvel_dq.bottomRows<3>(), obj.dvel_dv.bottomRows<3>());
      w.r3.setZero(6, 3 * n);
      const Eigen::Matrix3d I_w = R * chain.inertia * R.transpose();
      const Eigen::Vector3d Iw_w = I_w * w_o, Iw_a = I_w * alpha;
      w.r3.bottomRows<3>() = (I_w * skew(alpha) - skew(Iw_a)) * dth;
      w.r3.bottomRows<3>() -= (skew(Iw_w) - Sw * I_w) * dw - Sw * (I_w * Sw - skew(Iw_w)) * dth;
      r.resize(N);
      for (std::size_t i = 0; i < N; ++i)
      {
        r[i] = R * chain.grasps[i].translation(); // (2.30)
        const Matrix3x dr = -skew(r[i]) * dth;
        Matrix6x & r2 = w.r2[i];
        r2 = columns<Matrix6x>(ees[i].dacc_dq, ees[i].dacc_dv);
        r2.topRows<3>() -= (skew(alpha) + Sw * Sw) * dr - (skew(w_o.cross(r[i])) + Sw * skew(r[i])) * dw;
        if (opt.baumgarte && i > 0) // arm 1's errors vanish identically
        {
          Matrix6x de_rate, de;
          closurePartials(model, data, chain, i, ees[i], obj, r[i], dr, dw, dth, w, de_rate, de);
          r2 += opt.alpha * de_rate + opt.beta * de;
        }
        w.r3.bottomRows<3>() -= skew(val.h.col(i).head<3>()) * dr;
      }
    }

    /// dy = -(dR/dy)^-1 dR/dx by the value's Gauss factors (derivatives.py solve_linearized).
    void solveLinearized(
      const ChainConstants & chain, const GaussWorkspace & ws, const GaussResult & val,
      const std::vector<Eigen::Vector3d> & r, const DerivativesWorkspace & w, DerivativesResult & res)
    {
      const std::size_t N = chain.arms();
      const Eigen::Index m = w.r1.cols();
      Matrix6x rhs = -w.r3;
      std::vector<Matrix6x> u(N);
      std::vector<Eigen::MatrixXd> L(N);
      for (std::size_t i = 0; i < N; ++i)
      {
        L[i].noalias() = ws.Uinv[i] * ws.Uinv[i].transpose(); // Lambda_i^-1 = W_i W_i^T
        u[i].noalias() = ws.J[i] * (L[i] * w.r1.middleRows(chain.offset[i], chain.nv[i]));
        u[i] -= w.r2[i];
        const Matrix6x X = ws.M[i] * u[i];
        rhs.topRows<3>() -= X.topRows<3>();                          // G_i X = [X_f; r_i x X_f + X_t]
        rhs.bottomRows<3>() -= skew(r[i]) * X.topRows<3>() + X.bottomRows<3>();
      }
      res.a_o_dx = val.K.llt().solve(rhs);
      res.h_dx.resize(6 * Eigen::Index(N), m);
      res.ddq_dx.resize(w.r1.rows(), m);
      for (std::size_t i = 0; i < N; ++i)
      {
        Matrix6x Gt = res.a_o_dx;                                    // G_i^T d = [d_v - r_i x d_w; d_w]
        Gt.topRows<3>() -= skew(r[i]) * res.a_o_dx.bottomRows<3>();
        auto dh = res.h_dx.middleRows(6 * Eigen::Index(i), 6);
        dh.noalias() = ws.M[i] * (Gt + u[i]);
        res.ddq_dx.middleRows(chain.offset[i], chain.nv[i]).noalias() =
          L[i] * (ws.J[i].transpose() * dh - w.r1.middleRows(chain.offset[i], chain.nv[i]));
      }
    }
  } // namespace

  DerivativesWorkspace::DerivativesWorkspace(const pinocchio::Model & model, const ChainConstants & chain)
  : dtau_dq(Eigen::MatrixXd::Zero(model.nv, model.nv))
  , dtau_dv(Eigen::MatrixXd::Zero(model.nv, model.nv))
  , dtau_da(Eigen::MatrixXd::Zero(model.nv, model.nv))
  , vq(Matrix6x::Zero(6, model.nv))
  , vv(vq), aq(vq), av(vq), Jl(vq), Jw(vq)
  , r1(Eigen::MatrixXd::Zero(model.nv, 3 * model.nv))
  , r2(chain.arms(), Matrix6x::Zero(6, 3 * model.nv))
  , r3(Matrix6x::Zero(6, 3 * model.nv))
  {
    std::vector<pinocchio::JointIndex> joint_of(static_cast<std::size_t>(model.nv));
    for (pinocchio::JointIndex j = 1; j < pinocchio::JointIndex(model.njoints); ++j)
      for (int k = 0; k < model.joints[j].nv(); ++k)
        joint_of[static_cast<std::size_t>(model.joints[j].idx_v() + k)] = j;
    for (std::size_t i = 0; i < chain.arms(); ++i)
    {
      const Eigen::Index o = chain.offset[i], n = chain.nv[i];
      Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
      for (Eigen::Index a = 0; a < n; ++a)
        for (Eigen::Index b = 0; b < n; ++b)
        {
          const auto ja = joint_of[std::size_t(o + a)], jb = joint_of[std::size_t(o + b)];
          const auto & s = model.supports[jb];
          A(a, b) = (ja != jb && std::find(s.begin(), s.end(), ja) != s.end()) ? 1. : 0.;
        }
      supports.push_back(A);
    }
  }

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
    DerivativesResult & res)
  {
    gaussDynamics(model, data, chain, options, q, v, tau, ws, res.values);
    if (res.values.status & (OBJECT_NOT_SPD | KERNEL_FAILED))
      return;
    std::vector<Eigen::Vector3d> r;
    residualPartials(model, data, chain, options, q, v, res.values, dws, r);
    solveLinearized(chain, ws, res.values, r, dws, res);
  }

  void gaussDerivativesBatch(
    const pinocchio::Model & model,
    const ChainConstants & chain,
    GaussOptions options,
    const Eigen::Ref<const RowMatrixXd> & Q,
    const Eigen::Ref<const RowMatrixXd> & V,
    const Eigen::Ref<const RowMatrixXd> & T,
    const Eigen::Ref<const RowMatrixXd> & W,
    int threads,
    DerivativesBatch & out)
  {
    const Eigen::Index B = Q.rows(), n = model.nv, N = static_cast<Eigen::Index>(chain.arms());
    out.ddq = RowMatrixXd::Zero(B, n);
    out.a_o = RowMatrixXd::Zero(B, 6);
    out.h = RowMatrixXd::Zero(B, 6 * N);
    out.ddq_dx = RowMatrixXd::Zero(B, n * 3 * n);
    out.h_dx = RowMatrixXd::Zero(B, 6 * N * 3 * n);
    out.a_o_dx = RowMatrixXd::Zero(B, 6 * 3 * n);
    out.status = Eigen::VectorXi::Zero(B);
    const auto rows = [&](Eigen::Index begin, Eigen::Index end)
    {
      pinocchio::Data data(model);
      GaussWorkspace ws(model, chain);
      DerivativesWorkspace dws(model, chain);
      DerivativesResult res;
      GaussOptions opt = options;
      for (Eigen::Index k = begin; k < end; ++k)
      {
        if (W.rows() > 0)
        {
          opt.has_object_wrench = true;
          opt.object_wrench = W.row(k).transpose();
        }
        try
        {
          gaussDerivatives(model, data, chain, opt, Q.row(k).transpose(), V.row(k).transpose(),
                           T.row(k).transpose(), ws, dws, res);
        }
        catch (...)
        {
          out.status[k] = KERNEL_FAILED;
          continue;
        }
        out.status[k] = res.values.status;
        if (res.values.status)
          continue;
        out.ddq.row(k) = res.values.ddq.transpose();
        out.a_o.row(k) = res.values.a_o.transpose();
        out.h.row(k) = Eigen::Map<const Eigen::RowVectorXd>(res.values.h.data(), 6 * N); // 6 x N column-major
        Eigen::Map<RowMatrixXd>(out.ddq_dx.row(k).data(), n, 3 * n) = res.ddq_dx;
        Eigen::Map<RowMatrixXd>(out.h_dx.row(k).data(), 6 * N, 3 * n) = res.h_dx;
        Eigen::Map<RowMatrixXd>(out.a_o_dx.row(k).data(), 6, 3 * n) = res.a_o_dx;
      }
    };
    const auto fail = [&](Eigen::Index begin, Eigen::Index end) noexcept
    {
      for (Eigen::Index k = begin; k < end; ++k)
        out.status[k] = KERNEL_FAILED;
    };
    detail::parallelRows(B, threads, rows, fail);
  }
} // namespace coop_pin
