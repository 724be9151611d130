// Exact partials of the Gauss dynamics (derivatives.hpp); follows coop_pin/dynamics/derivatives.py.
#include "coop_pin/derivatives.hpp"

#include <algorithm>
#include <stdexcept>
#include <type_traits>

#include <pinocchio/algorithm/rnea-derivatives.hpp>

namespace coop_pin
{
  namespace
  {
    using CRef = Eigen::Ref<const Eigen::VectorXd>;

    Eigen::Matrix3d skew(const Eigen::Vector3d & a)
    {
      return pinocchio::skew(a);
    }

    /// Frame f.frame (derivatives.py frame_terms) into f, in world axes from the world-frame terms of
    /// the RNEA partials' forward pass at the solution's ddq (revoluteRneaDerivatives or
    /// computeRNEADerivatives): the spatial twist ov_j and
    /// acceleration oa_j = d/dt ov_j of the frame's joint j at the world origin, the world Jacobian
    /// columns S_k (data.J) and dJ_k = ov_k x S_k (data.dJ); the placement data.oMf is the value
    /// solve's. The joint's partials are those of Pinocchio's getJointAccelerationDerivatives (WORLD),
    ///   dov_j/dq_k = (ov_p - ov_j) x S_k, doa_j/dv_k = dov_j/dq_k + dJ_k,
    ///   doa_j/dq_k = (oa_p - oa_j) x S_k + (ov_p - ov_j) x dJ_k   (p the parent of k's joint),
    /// moved to the frame origin x: the twist [v_O + w x x; w] and classical acceleration
    /// [a_O + w_dot x x + w x v_x; w_dot], differentiated with dx/dq_k = S_k,v + S_k,w x x. Columns
    /// off the frame's support stay zero.
    void framePartials(const pinocchio::Data & data, const ChainConstants & chain, FramePartials & f)
    {
      using Vec3 = Eigen::Vector3d;
      const Eigen::Index o = chain.offset[f.arm];
      const pinocchio::Motion & V = data.ov[f.joint], & A = data.oa[f.joint];
      f.oMf = data.oMf[f.frame];
      const Vec3 & x = f.oMf.translation();
      const Vec3 w = V.angular(), w_dot = A.angular();
      const Vec3 v_x = V.linear() + w.cross(x);
      f.vel << v_x, w;
      f.acc << A.linear() + w_dot.cross(x) + w.cross(v_x), w_dot;
      for (std::size_t c = 0; c < f.cols.size(); ++c)
      {
        const Eigen::Index k = f.cols[c];
        const auto S = data.J.col(o + k), dJ = data.dJ.col(o + k);
        const Vec3 Sv = S.head<3>(), Sw = S.tail<3>();
        const pinocchio::JointIndex p = f.parents[c];
        const Vector6 Vr = (p > 0 ? data.ov[p].toVector() : Vector6::Zero()) - V.toVector();
        const Vector6 Ar = (p > 0 ? data.oa[p].toVector() : Vector6::Zero()) - A.toVector();
        const Vec3 Vr_v = Vr.head<3>(), Vr_w = Vr.tail<3>(), Ar_v = Ar.head<3>(), Ar_w = Ar.tail<3>();
        const Vec3 dJv = dJ.head<3>(), dJw = dJ.tail<3>();
        const Vec3 dV_v = Vr_w.cross(Sv) + Vr_v.cross(Sw), dV_w = Vr_w.cross(Sw);          // dov_j/dq_k
        const Vec3 dA_v = Ar_w.cross(Sv) + Ar_v.cross(Sw) + Vr_w.cross(dJv) + Vr_v.cross(dJw); // doa_j/dq_k
        const Vec3 dA_w = Ar_w.cross(Sw) + Vr_w.cross(dJw);
        const Vec3 dAv_v = dV_v + dJv, dAv_w = dV_w + dJw;                                     // doa_j/dv_k
        const Vec3 Jx = Sv + Sw.cross(x);                                                      // dx/dq_k
        const Vec3 dvx = dV_v + dV_w.cross(x) + w.cross(Jx);                                   // dv_x/dq_k
        f.dvel_dq.col(k) << dvx, dV_w;
        f.dvel_dv.col(k) << Jx, Sw;
        f.dacc_dq.col(k) << dA_v + dA_w.cross(x) + w_dot.cross(Jx) + dV_w.cross(v_x) + w.cross(dvx), dA_w;
        f.dacc_dv.col(k) << dAv_v + dAv_w.cross(x) + Sw.cross(v_x) + w.cross(Jx), dAv_w;
        f.J_theta.col(k) = Sw;
      }
      const Eigen::Matrix3d Rt = f.oMf.rotation().transpose();
      f.J_local.topRows<3>().noalias() = Rt.lazyProduct(f.dvel_dv.topRows<3>());
      f.J_local.bottomRows<3>().noalias() = Rt.lazyProduct(f.J_theta);
    }

    /// d(J_i^T h_i)/dq_i at fixed h_i (world axes at EE i) into w.D (derivatives.py
    /// jacobian_transpose_derivative): [(S_j x S_k) . f_w]_{kj} - J_theta^T S(f) J_p, with the world
    /// Jacobian columns S_k of data.J and the EE Jacobian ws.J[i] of the value's solve.
    void jacobianTransposeDerivative(
      const pinocchio::Data & data, const ChainConstants & chain, const GaussWorkspace & ws, std::size_t i,
      const Vector6 & h, DerivativesWorkspace & w)
    {
      const Eigen::Index o = chain.offset[i], n = chain.nv[i];
      const Eigen::Vector3d f = h.head<3>(), t = h.tail<3>() + data.oMf[chain.ee_frames[i]].translation().cross(f);
      auto D = w.D.topLeftCorner(n, n);
      for (Eigen::Index k = 0; k < n; ++k)
        for (Eigen::Index j = 0; j < n; ++j)
        {
          if (w.supports[i](j, k) == 0.)
          {
            D(k, j) = 0.;
            continue;
          }
          const Eigen::Vector3d vj = data.J.col(o + j).head<3>(), wj = data.J.col(o + j).tail<3>();
          const Eigen::Vector3d vk = data.J.col(o + k).head<3>(), wk = data.J.col(o + k).tail<3>();
          D(k, j) = (wj.cross(vk) + vj.cross(wk)).dot(f) + wj.cross(wk).dot(t);
        }
      auto SfJp = w.t3.leftCols(n);
      SfJp.noalias() = skew(f).lazyProduct(ws.J[i].topRows<3>());
      D.noalias() -= ws.J[i].bottomRows<3>().transpose().lazyProduct(SfJp);
    }

    /// Adds alpha de_rate_i + beta de_i, the Baumgarte terms of arm i > 1 (derivatives.py
    /// closure_partials), to r2_own (over (q_i | v_i)) and r2_obj (over (q_1 | v_1)).
    void addClosurePartials(
      const ChainConstants & chain, const GaussOptions & opt, std::size_t i, const FramePartials & ee,
      const FramePartials & obj, const Eigen::Vector3d & r, DerivativesWorkspace & w)
    {
      const Eigen::Index n = chain.nv[i], n1 = chain.nv[0];
      const pinocchio::SE3 & g = chain.grasps[i];
      const pinocchio::SE3 wMd = obj.oMf * g, X = wMd.actInv(ee.oMf);
      Matrix6 Jlog;
      pinocchio::Jlog6(X, Jlog);
      const Vector6 xi = pinocchio::log6(X).toVector();
      const Eigen::Matrix3d Rd = wMd.rotation();
      const Matrix6 RJlog = (Matrix6() << Rd * Jlog.topRows<3>(), Rd * Jlog.bottomRows<3>()).finished();
      // arm i's own columns: de = blockdiag(Rd, Rd) Jlog J_ee (q_i only), de_rate = d(J_i v_i)
      Matrix6x & r2 = w.r2_own[i];
      r2.leftCols(n).noalias() += opt.beta * RJlog.lazyProduct(ee.J_local);
      r2.leftCols(n) += opt.alpha * ee.dvel_dq;
      r2.rightCols(n) += opt.alpha * ee.dvel_dv;
      // arm 1's columns: the object frame's part of the relative Jacobian and of G_i^T [p_dot_o; w_o]
      auto J_rel = w.J_rel.leftCols(n1);
      J_rel.noalias() = ((X.inverse().toActionMatrix() * g.inverse().toActionMatrix())).lazyProduct(obj.J_local);
      auto de = w.de.leftCols(n1);
      de.noalias() = -RJlog.lazyProduct(J_rel);
      de.topRows<3>().noalias() -= skew(Rd * xi.head<3>()).lazyProduct(obj.J_theta);
      de.bottomRows<3>().noalias() -= skew(Rd * xi.tail<3>()).lazyProduct(obj.J_theta);
      Matrix6x & r2o = w.r2_obj[i];
      r2o.leftCols(n1) += opt.beta * de;
      // de_rate over (q_1 | v_1): -[dv_o - S(r) dw + S(w_o) dr; dw]
      auto & rate = w.de_rate;
      rate.topLeftCorner(3, n1) = obj.dvel_dq.topRows<3>();
      rate.topRightCorner(3, n1) = obj.dvel_dv.topRows<3>();
      rate.topRows<3>().noalias() -= skew(r).lazyProduct(w.dw);
      rate.topRows<3>().noalias() += skew(obj.vel.tail<3>()).lazyProduct(w.dr);
      rate.bottomRows<3>() = w.dw;
      r2o -= opt.alpha * rate;
    }

    /// a x b for motions a = [a_v; a_w], b = [b_v; b_w]: [a_w x b_v + a_v x b_w; a_w x b_w].
    template<typename A, typename B>
    Vector6 motionCross(const A & a, const B & b)
    {
      Vector6 out;
      out.head<3>() = a.template tail<3>().cross(b.template head<3>()) + a.template head<3>().cross(b.template tail<3>());
      out.tail<3>() = a.template tail<3>().cross(b.template tail<3>());
      return out;
    }

    /// m x* f for a motion m = [m_v; m_w] and a force f = [f_l; f_a]: [m_w x f_l; m_w x f_a + m_v x f_l].
    template<typename M, typename F>
    Vector6 forceCross(const M & m, const F & f)
    {
      Vector6 out;
      out.head<3>() = m.template tail<3>().cross(f.template head<3>());
      out.tail<3>() = m.template tail<3>().cross(f.template tail<3>()) + m.template head<3>().cross(f.template head<3>());
      return out;
    }

    /// dtau/dq and dtau/dv of the RNEA at (q, v, ddq) into w.dtau_dq, w.dtau_dv for an all-revolute model
    /// (ws.passes.active), on the value pass's placements, world twists ov_i and Jacobian columns S_i
    /// (gaussDynamics' chainPasses at the same q, v): Pinocchio's computeRNEADerivatives in world axes at
    /// the world origin, term for term, on one column per joint and WorldInertia, without dtau/da
    /// (Lambda is the value's). Forward: oa_i = oa_p + S_i ddq_i + (ov_p x S_i) qd_i, dJ_i = ov_i x S_i,
    /// dVdq_i = ov_p x S_i, dAdq_i = (oa_p - g) x S_i + ov_p x dVdq_i, dAdv_i = dJ_i + dVdq_i, the body's
    /// force of_i = Y_i (oa_i - g) + ov_i x* Y_i ov_i and the variation of its inertia
    /// dY_i x = d/dt(Y_i) x + x x* (Y_i ov_i) (Pinocchio's doYcrb): with the momentum [f_l; f_a] = Y_i ov_i
    /// and d/dt h = f_l, dY_i [x_v; x_w] = [-2 f_l x x_w; (d/dt I_O - S(f_a)) x_w],
    /// d/dt I_O = S(w) I_O - I_O S(w) - S(v) S(h) - S(h) S(v). Backward, over composites (Y, dY, of summed
    /// over the subtree): dFda_i = Y S_i, dFdq_i = dY dVdq_i + Y dAdq_i, dYtJ_i = dY^T S_i,
    /// dtau_j/dq_i = dFda_j . dAdq_i + dYtJ_j . dVdq_i and dtau_j/dv_i = dFda_j . dAdv_i + dYtJ_j . S_i for j
    /// strictly below i, dtau_i/dq_j = S_i . dFdq_j (then dFdq_i += S_i x* of_i), dFdv_i = dY S_i + Y dAdv_i and
    /// dtau_i/dv_j = S_i . dFdv_j for j in i's subtree. Writes data.oa (with ddq) and data.dJ, which
    /// framePartials reads, as computeRNEADerivatives does.
    void revoluteRneaDerivatives(
      const pinocchio::Model & model, pinocchio::Data & data, const CRef & v, const Eigen::VectorXd & ddq,
      DerivativesWorkspace & w)
    {
      using Vec3 = Eigen::Vector3d;
      const pinocchio::JointIndex njoints = pinocchio::JointIndex(model.njoints);
      Vector6 g = Vector6::Zero();
      g.head<3>() = model.gravity.linear();
      for (pinocchio::JointIndex i = 1; i < njoints; ++i)
      {
        const Eigen::Index c = model.idx_vs[i];
        const pinocchio::JointIndex p = model.parents[i];
        const auto S = data.J.col(c);
        const Vector6 ov = data.ov[i].toVector();
        const Vector6 ovp = p > 0 ? data.ov[p].toVector() : Vector6::Zero();
        const Vector6 oap = p > 0 ? data.oa[p].toVector() : Vector6::Zero();
        const Vector6 dVdq = motionCross(ovp, S);
        data.dVdq.col(c) = dVdq;
        data.dJ.col(c) = motionCross(ov, S);
        const Vector6 oa = oap + ddq[c] * S + v[c] * dVdq;
        data.oa[i].toVector() = oa;
        data.dAdq.col(c) = motionCross(oap - g, S) + motionCross(ovp, dVdq);
        data.dAdv.col(c) = data.dJ.col(c) + dVdq;
        const WorldInertia & Y = w.Y[i] = WorldInertia::placed(model.inertias[i], data.oMi[i]);
        const Vector6 mom = Y.act(ov.head<3>(), ov.tail<3>());
        data.of[i].toVector() = Y.act(oa.head<3>() - g.head<3>(), oa.tail<3>()) + forceCross(ov, mom);
        const Eigen::Matrix3d I = Y.I.matrix(), Sw = pinocchio::skew(Vec3(ov.tail<3>()));
        const Eigen::Matrix3d Sv = pinocchio::skew(Vec3(ov.head<3>())), Sh = pinocchio::skew(Y.h);
        w.dY_w[i] = -2. * mom.head<3>();
        w.dY_ww[i].noalias() = Sw * I - I * Sw - Sv * Sh - Sh * Sv;
        w.dY_ww[i] -= pinocchio::skew(Vec3(mom.tail<3>()));
      }
      for (pinocchio::JointIndex i = njoints - 1; i > 0; --i)
      {
        const Eigen::Index c = model.idx_vs[i], n = data.nvSubtree[i];
        const pinocchio::JointIndex p = model.parents[i];
        const auto S = data.J.col(c);
        const WorldInertia & Y = w.Y[i];
        const Vec3 & b = w.dY_w[i];
        const Eigen::Matrix3d & B = w.dY_ww[i];
        const auto dY = [&](const auto & x) // dY x, composite
        {
          Vector6 out;
          out.head<3>() = b.cross(x.template tail<3>());
          out.tail<3>().noalias() = B * x.template tail<3>();
          return out;
        };
        const auto dVdq = data.dVdq.col(c), dAdq = data.dAdq.col(c), dAdv = data.dAdv.col(c);
        data.dFda.col(c) = Y.act(S.head<3>(), S.tail<3>());
        data.dFdq.col(c) = dY(dVdq) + Y.act(dAdq.head<3>(), dAdq.tail<3>());
        w.dYtJ.col(c).head<3>().setZero();
        w.dYtJ.col(c).tail<3>().noalias() = B.transpose() * S.tail<3>() - b.cross(S.head<3>());
        for (Eigen::Index j = c + 1; j < c + n; ++j)
        {
          w.dtau_dq(j, c) = data.dFda.col(j).dot(dAdq) + w.dYtJ.col(j).dot(dVdq);
          w.dtau_dv(j, c) = data.dFda.col(j).dot(dAdv) + w.dYtJ.col(j).dot(S);
        }
        for (Eigen::Index j = c; j < c + n; ++j)
          w.dtau_dq(c, j) = S.dot(data.dFdq.col(j));
        data.dFdq.col(c) += forceCross(S, data.of[i].toVector());
        data.dFdv.col(c) = dY(S) + Y.act(dAdv.head<3>(), dAdv.tail<3>());
        for (Eigen::Index j = c; j < c + n; ++j)
          w.dtau_dv(c, j) = S.dot(data.dFdv.col(j));
        if (p > 0)
        {
          w.Y[p] += Y;
          w.dY_w[p] += b;
          w.dY_ww[p] += B;
          data.of[p] += data.of[i];
        }
      }
    }

    /// dR/dx at the solution (derivatives.py residual_partials), block by block into w.r1, r2_own,
    /// r2_obj, r3; needs the value's solve (ws.J, ws.r) and data after it.
    void residualPartials(
      const pinocchio::Model & model, pinocchio::Data & data, const ChainConstants & chain, const GaussOptions & opt,
      const CRef & q, const CRef & v, const GaussWorkspace & ws, const GaussResult & val, DerivativesWorkspace & w)
    {
      const std::size_t N = chain.arms();
      const Eigen::Index n1 = chain.nv[0];
      if (ws.passes.active)
        revoluteRneaDerivatives(model, data, v, val.ddq, w);
      else
        pinocchio::computeRNEADerivatives(model, data, q, v, val.ddq, w.dtau_dq, w.dtau_dv, w.dtau_da);
      for (std::size_t i = 0; i < N; ++i)
      {
        const Eigen::Index o = chain.offset[i], n = chain.nv[i];
        jacobianTransposeDerivative(data, chain, ws, i, val.h.col(i), w);
        w.r1[i].leftCols(n) = w.dtau_dq.block(o, o, n, n) - w.D.topLeftCorner(n, n);
        w.r1[i].rightCols(n) = w.dtau_dv.block(o, o, n, n);
        framePartials(data, chain, w.frames[i]);
      }
      FramePartials & obj = w.frames[N];
      framePartials(data, chain, obj);
      const Eigen::Matrix3d R = obj.oMf.rotation(), Sw = skew(obj.vel.tail<3>());
      const Eigen::Vector3d w_o = obj.vel.tail<3>(), alpha = val.a_o.tail<3>();
      w.dth.leftCols(n1) = obj.J_theta;                                   // over (q_1 | v_1): [J_theta | 0]
      w.dw << obj.dvel_dq.bottomRows<3>(), obj.dvel_dv.bottomRows<3>();
      const Eigen::Matrix3d I_w = R * chain.inertia * R.transpose();
      const Eigen::Vector3d Iw_w = I_w * w_o, Iw_a = I_w * alpha;
      const Eigen::Matrix3d K_th = I_w * skew(alpha) - skew(Iw_a) + Sw * (I_w * Sw - skew(Iw_w));
      auto r3 = w.r3.bottomRows<3>();
      r3.noalias() = K_th.lazyProduct(w.dth);
      r3.noalias() -= (skew(Iw_w) - Sw * I_w).lazyProduct(w.dw);
      for (std::size_t i = 0; i < N; ++i)
      {
        const Eigen::Vector3d & r = ws.r[i]; // (2.30)
        w.dr.noalias() = -skew(r).lazyProduct(w.dth);
        const FramePartials & ee = w.frames[i];
        w.r2_own[i] << ee.dacc_dq, ee.dacc_dv;
        Matrix6x & r2o = w.r2_obj[i];
        r2o.bottomRows<3>().setZero();
        r2o.topRows<3>().noalias() = -(skew(alpha) + Sw * Sw).lazyProduct(w.dr);
        r2o.topRows<3>().noalias() += (skew(w_o.cross(r)) + Sw * skew(r)).lazyProduct(w.dw);
        if (opt.baumgarte && i > 0) // arm 1's errors vanish identically
          addClosurePartials(chain, opt, i, ee, obj, r, w);
        if (i == 0) // arm 1's own columns are the object's
          w.r2_own[0] += r2o;
        r3.noalias() -= skew(val.h.col(i).head<3>()).lazyProduct(w.dr);
      }
    }

    /// out.row(r) = sum_k C(r, k) X.row(k) over the 6 rows of the row-major X: a product by a
    /// 6-column C as one pass of contiguous, vectorized row updates per output row (Eigen's
    /// general product costs more than the flops at these sizes).
    template<typename Coef, typename In, typename Out>
    void combineRows(const Coef & C, const In & X, Out && out)
    {
      for (Eigen::Index r = 0; r < out.rows(); ++r)
        out.row(r) = C(r, 0) * X.row(0) + C(r, 1) * X.row(1) + C(r, 2) * X.row(2) + C(r, 3) * X.row(3)
                     + C(r, 4) * X.row(4) + C(r, 5) * X.row(5);
    }

    /// Columns (q_i | v_i | tau_i) of arm i in the 3 nv columns of a partial.
    template<typename Mat, typename Fn>
    void forOwnColumns(Eigen::Index nv, Eigen::Index o, Eigen::Index n, Mat && x, Fn && fn)
    {
      for (Eigen::Index c = 0; c < 3; ++c)
        fn(x.middleCols(c * nv + o, n), c);
    }

    /// fn(std::integral_constant<int, NV>()) with NV = n for the usual arm sizes 6 and 7 (fixed-size
    /// products that unroll), Eigen::Dynamic for any other.
    template<typename Fn>
    void withArmSize(Eigen::Index n, Fn && fn)
    {
      switch (n)
      {
      case 6:
        return fn(std::integral_constant<int, 6>());
      case 7:
        return fn(std::integral_constant<int, 7>());
      default:
        return fn(std::integral_constant<int, Eigen::Dynamic>());
      }
    }

    /// Arm i's own block of the linearized solve: w.A[i] = J_i Lambda_i^-1 = B_i W_i^T,
    /// w.L[i] = Lambda_i^-1 = W_i W_i^T and w.X_own[i] = M_i u_i over (q_i | v_i | tau_i), with
    /// u_i = [A_i dR1_i - dR2_i | -A_i].
    template<int NV>
    void ownBlock(const GaussWorkspace & ws, std::size_t i, Eigen::Index n, DerivativesWorkspace & w)
    {
      constexpr int NV2 = NV == Eigen::Dynamic ? Eigen::Dynamic : 2 * NV;
      constexpr int NV3 = NV == Eigen::Dynamic ? Eigen::Dynamic : 3 * NV;
      const Eigen::Map<const Eigen::Matrix<double, NV, NV>> W(ws.Uinv[i].data(), n, n);
      const Eigen::Map<const Eigen::Matrix<double, 6, NV>> B(ws.B[i].data(), 6, n);
      const Eigen::Map<const Eigen::Matrix<double, NV, NV2>> r1(w.r1[i].data(), n, 2 * n);
      const Eigen::Map<const Eigen::Matrix<double, 6, NV2>> r2(w.r2_own[i].data(), 6, 2 * n);
      Eigen::Map<Eigen::Matrix<double, 6, NV>> A(w.A[i].data(), 6, n);
      Eigen::Map<Eigen::Matrix<double, NV, NV>> L(w.L[i].data(), n, n);
      Eigen::Map<Eigen::Matrix<double, 6, NV3>> u(w.U.data(), 6, 3 * n), X(w.X_own[i].data(), 6, 3 * n);
      A.noalias() = B.lazyProduct(W.transpose());
      L.noalias() = W.lazyProduct(W.transpose());
      u.template leftCols<NV2>(2 * n).noalias() = A.lazyProduct(r1);
      u.template leftCols<NV2>(2 * n) -= r2;
      u.template rightCols<NV>(n) = -A;
      X.noalias() = ws.M[i].lazyProduct(u);
    }

    /// dddq_i -= Lambda_i^-1 dR1_i on arm i's own columns (q_i | v_i | tau_i; d/dtau_i of R1_i is -I).
    template<int NV, typename Rows>
    void ownCorrection(const DerivativesWorkspace & w, std::size_t i, Eigen::Index nv, Eigen::Index o, Eigen::Index n,
                       Rows && dddq)
    {
      constexpr int NV2 = NV == Eigen::Dynamic ? Eigen::Dynamic : 2 * NV;
      const Eigen::Map<const Eigen::Matrix<double, NV, NV>> L(w.L[i].data(), n, n);
      const Eigen::Map<const Eigen::Matrix<double, NV, NV2>> r1(w.r1[i].data(), n, 2 * n);
      dddq.middleCols(o, n).noalias() -= L.lazyProduct(r1.template leftCols<NV>(n));
      dddq.middleCols(nv + o, n).noalias() -= L.lazyProduct(r1.template rightCols<NV>(n));
      dddq.middleCols(2 * nv + o, n) += L;
    }

    /// dy = -(dR/dy)^-1 dR/dx by the value's Gauss factors (derivatives.py solve_linearized), block-sparse:
    /// u_i = J_i Lambda_i^-1 dR1_i - dR2_i on arm i's and arm 1's columns, X_i = M_i u_i,
    /// K dx_o = -dR3 - sum_i G_i X_i, dh_i = M_i G_i^T dx_o + X_i, dddq_i = Lambda_i^-1 (J_i^T dh_i - dR1_i).
    void solveLinearized(
      const pinocchio::Model & model, const ChainConstants & chain, const GaussWorkspace & ws, const GaussResult & val,
      DerivativesWorkspace & w, DerivativesResult & res)
    {
      const std::size_t N = chain.arms();
      const Eigen::Index nv = model.nv, o1 = chain.offset[0], n1 = chain.nv[0];
      RowMatrixXd & rhs = w.rhs; // 6 x 3nv
      rhs.setZero();
      rhs.middleCols(o1, n1) = -w.r3.leftCols(n1);
      rhs.middleCols(nv + o1, n1) = -w.r3.rightCols(n1);
      const auto subtractGrasp = [](const Eigen::Vector3d & r, const auto & X, auto && out)
      { // out -= G_i X = [X_f; r_i x X_f + X_t]
        out.template topRows<3>() -= X.template topRows<3>();
        out.template bottomRows<3>().noalias() -= skew(r).lazyProduct(X.template topRows<3>());
        out.template bottomRows<3>() -= X.template bottomRows<3>();
      };
      for (std::size_t i = 0; i < N; ++i)
      {
        const Eigen::Index o = chain.offset[i], n = chain.nv[i];
        withArmSize(n, [&](auto size) { ownBlock<decltype(size)::value>(ws, i, n, w); });
        const Matrix6x & X = w.X_own[i];
        forOwnColumns(nv, o, n, rhs, [&](auto && cols, Eigen::Index c) { subtractGrasp(ws.r[i], X.middleCols(c * n, n), cols); });
        if (i > 0)
        {
          w.X_obj[i].noalias() = -ws.M[i].lazyProduct(w.r2_obj[i]);
          subtractGrasp(ws.r[i], w.X_obj[i].leftCols(n1), rhs.middleCols(o1, n1));
          subtractGrasp(ws.r[i], w.X_obj[i].rightCols(n1), rhs.middleCols(nv + o1, n1));
        }
      }
      Matrix6 K_inv;
      if (!detail::inverseSpd(val.K, K_inv)) // the value's Cholesky of K succeeded: round-off at the edge
        throw std::runtime_error("coop_pin: the object-level matrix K is not positive definite");
      combineRows(K_inv, rhs, res.a_o_dx);
      for (std::size_t i = 0; i < N; ++i)
      {
        const Eigen::Index o = chain.offset[i], n = chain.nv[i];
        const Eigen::Matrix3d S = skew(ws.r[i]);
        Matrix6 Z = ws.M[i]; // M_i G_i^T: G_i^T = [[I, -S(r_i)], [0, I]]
        Z.rightCols<3>().noalias() -= ws.M[i].leftCols<3>() * S;
        auto dh = res.h_dx.middleRows(6 * Eigen::Index(i), 6);
        combineRows(Z, res.a_o_dx, dh);
        forOwnColumns(nv, o, n, dh, [&](auto && cols, Eigen::Index c) { cols += w.X_own[i].middleCols(c * n, n); });
        if (i > 0)
        {
          dh.middleCols(o1, n1) += w.X_obj[i].leftCols(n1);
          dh.middleCols(nv + o1, n1) += w.X_obj[i].rightCols(n1);
        }
        auto dddq = res.ddq_dx.middleRows(o, n);
        combineRows(w.A[i].transpose(), dh, dddq);
        withArmSize(n, [&](auto size) { ownCorrection<decltype(size)::value>(w, i, nv, o, n, dddq); });
      }
    }
  } // namespace

  FramePartials::FramePartials(
    const pinocchio::Model & model, const ChainConstants & chain, pinocchio::FrameIndex frame_, std::size_t arm_)
  : frame(frame_)
  , joint(model.frames[frame_].parentJoint)
  , arm(arm_)
  , vel(Vector6::Zero())
  , acc(Vector6::Zero())
  , dvel_dq(Matrix6x::Zero(6, chain.nv[arm_]))
  , dvel_dv(dvel_dq), dacc_dq(dvel_dq), dacc_dv(dvel_dq), J_local(dvel_dq)
  , J_theta(Matrix3x::Zero(3, chain.nv[arm_]))
  {
    const Eigen::Index o = chain.offset[arm], n = chain.nv[arm];
    for (const pinocchio::JointIndex j : model.supports[joint])
      for (int k = 0; j > 0 && k < model.nvs[j]; ++k)
        if (model.idx_vs[j] + k >= o && model.idx_vs[j] + k < o + n)
        {
          cols.push_back(model.idx_vs[j] + k - o);
          parents.push_back(model.parents[j]);
        }
  }

  DerivativesWorkspace::DerivativesWorkspace(const pinocchio::Model & model, const ChainConstants & chain)
  : dtau_dq(Eigen::MatrixXd::Zero(model.nv, model.nv))
  , dtau_dv(dtau_dq), dtau_da(dtau_dq)
  , Y(model.njoints)
  , dY_w(model.njoints, Eigen::Vector3d::Zero())
  , dY_ww(model.njoints, Eigen::Matrix3d::Zero())
  , dYtJ(Matrix6x::Zero(6, model.nv))
  , r3(Matrix6x::Zero(6, 2 * chain.nv.at(0)))
  , dth(Matrix3x::Zero(3, 2 * chain.nv[0]))
  , dw(dth), dr(dth)
  , de(Matrix6x::Zero(6, chain.nv[0]))
  , de_rate(Matrix6x::Zero(6, 2 * chain.nv[0]))
  , J_rel(de)
  , rhs(RowMatrixXd::Zero(6, 3 * model.nv))
  {
    const Eigen::Index n_max = *std::max_element(chain.nv.begin(), chain.nv.end());
    U = Matrix6x::Zero(6, 3 * n_max);
    t3 = Matrix3x::Zero(3, n_max);
    D = Eigen::MatrixXd::Zero(n_max, n_max);
    std::vector<pinocchio::JointIndex> joint_of(static_cast<std::size_t>(model.nv));
    for (pinocchio::JointIndex j = 1; j < pinocchio::JointIndex(model.njoints); ++j)
      for (int k = 0; k < model.joints[j].nv(); ++k)
        joint_of[static_cast<std::size_t>(model.joints[j].idx_v() + k)] = j;
    const auto supported = [&](pinocchio::JointIndex a, pinocchio::JointIndex b) // a supports b
    {
      const auto & s = model.supports[b];
      return std::find(s.begin(), s.end(), a) != s.end();
    };
    for (std::size_t i = 0; i < chain.arms(); ++i)
    {
      const Eigen::Index o = chain.offset[i], n = chain.nv[i];
      const pinocchio::JointIndex ee_joint = model.frames[chain.ee_frames[i]].parentJoint;
      Eigen::MatrixXd S = Eigen::MatrixXd::Zero(n, n);
      for (Eigen::Index a = 0; a < n; ++a)
        for (Eigen::Index b = 0; b < n; ++b)
        {
          const auto ja = joint_of[std::size_t(o + a)], jb = joint_of[std::size_t(o + b)];
          S(a, b) = (ja != jb && supported(ja, jb) && supported(jb, ee_joint)) ? 1. : 0.;
        }
      supports.push_back(S);
      frames.emplace_back(model, chain, chain.ee_frames[i], i);
      r1.push_back(Eigen::MatrixXd::Zero(n, 2 * n));
      r2_own.push_back(Matrix6x::Zero(6, 2 * n));
      r2_obj.push_back(Matrix6x::Zero(6, 2 * chain.nv[0]));
      A.push_back(Matrix6x::Zero(6, n));
      L.push_back(Eigen::MatrixXd::Zero(n, n));
      X_own.push_back(Matrix6x::Zero(6, 3 * n));
      X_obj.push_back(Matrix6x::Zero(6, 2 * chain.nv[0]));
    }
    frames.emplace_back(model, chain, chain.object_frame, 0); // the object frame, rigidly on EE 1
  }

  void gaussDerivatives(
    const pinocchio::Model & model,
    pinocchio::Data & data,
    const ChainConstants & chain,
    const GaussOptions & options,
    const CRef & q,
    const CRef & v,
    const CRef & tau,
    GaussWorkspace & ws,
    DerivativesWorkspace & dws,
    DerivativesResult & res)
  {
    gaussDynamics(model, data, chain, options, q, v, tau, ws, res.values);
    if (res.values.status & (OBJECT_NOT_SPD | KERNEL_FAILED))
      return;
    const Eigen::Index nv = model.nv;
    res.ddq_dx.resize(nv, 3 * nv);
    res.h_dx.resize(6 * Eigen::Index(chain.arms()), 3 * nv);
    res.a_o_dx.resize(6, 3 * nv);
    residualPartials(model, data, chain, options, q, v, ws, res.values, dws);
    solveLinearized(model, chain, ws, res.values, dws, res);
  }

  void gaussDerivativesBatch(
    const pinocchio::Model & model, const ChainConstants & chain, const GaussOptions & options, const BatchStates & states,
    DerivativesBatch & out)
  {
    const Eigen::Index B = states.Q.rows(), n = model.nv, N = static_cast<Eigen::Index>(chain.arms());
    out.ddq = RowMatrixXd::Zero(B, n);
    out.a_o = RowMatrixXd::Zero(B, 6);
    out.h = RowMatrixXd::Zero(B, 6 * N);
    out.ddq_dx = RowMatrixXd::Zero(B, n * 3 * n);
    out.h_dx = RowMatrixXd::Zero(B, 6 * N * 3 * n);
    out.a_o_dx = RowMatrixXd::Zero(B, 6 * 3 * n);
    out.status = Eigen::VectorXi::Zero(B);
    struct Scratch
    {
      Scratch(const pinocchio::Model & model, const ChainConstants & chain) : ws(model, chain), dws(model, chain) {}
      GaussWorkspace ws;
      DerivativesWorkspace dws;
      DerivativesResult res;
    };
    const auto solve = [&](Eigen::Index k, pinocchio::Data & data, Scratch & s, const GaussOptions & opt)
    {
      gaussDerivatives(model, data, chain, opt, states.Q.row(k).transpose(), states.V.row(k).transpose(),
                       states.T.row(k).transpose(), s.ws, s.dws, s.res);
      const int status = s.res.values.status;
      if (status == 0)
      {
        out.ddq.row(k) = s.res.values.ddq.transpose();
        out.a_o.row(k) = s.res.values.a_o.transpose();
        out.h.row(k) = Eigen::Map<const Eigen::RowVectorXd>(s.res.values.h.data(), 6 * N); // 6 x N column-major
        Eigen::Map<RowMatrixXd>(out.ddq_dx.row(k).data(), n, 3 * n) = s.res.ddq_dx;
        Eigen::Map<RowMatrixXd>(out.h_dx.row(k).data(), 6 * N, 3 * n) = s.res.h_dx;
        Eigen::Map<RowMatrixXd>(out.a_o_dx.row(k).data(), 6, 3 * n) = s.res.a_o_dx;
      }
      return status;
    };
    detail::batchRows<Scratch>(model, chain, options, states, out.status, solve);
  }
} // namespace coop_pin
