// One period of position-based impedance (position_impedance.hpp).
#include "coop_pin/position_impedance.hpp"

#include <cmath>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace coop_pin
{
  using Vector6 = Eigen::Matrix<double, 6, 1>;

  PositionImpedanceWorkspace::PositionImpedanceWorkspace(const pinocchio::Model & arm, const pinocchio::Model & model)
  : kin(arm)
  , dyn(model)
  , a0(arm.nv)
  , mu(arm.nv)
  , W(arm.nv, 6)
  {
  }

  Vector6 stiffnessWrench(const pinocchio::SE3 & wMee, const pinocchio::SE3 & wMdes, double k, double kappa)
  {
    const Eigen::Matrix3d R = wMee.rotation() * wMdes.rotation().transpose();
    const double tr = R(0, 0) + R(1, 1) + R(2, 2);
    double eta;
    Eigen::Vector3d eps;
    if (tr > -0.5)
    {
      eta = 0.5 * std::sqrt(1.0 + tr);
      const double f = 4.0 * eta;
      eps << (R(2, 1) - R(1, 2)) / f, (R(0, 2) - R(2, 0)) / f, (R(1, 0) - R(0, 1)) / f;
    }
    else // near a half turn: Eigen's conversion, as pin.Quaternion(R) in model/spatial.py quat_wxyz
    {
      Eigen::Quaterniond quat(R);
      if (quat.w() < 0.0)
        quat.coeffs() *= -1.0;
      eta = quat.w();
      eps = quat.vec();
    }
    const double c = 2.0 * kappa * eta; // kappa'
    Vector6 hK;
    hK << k * (wMee.translation() - wMdes.translation()), c * eps;
    return hK;
  }

  void positionImpedancePeriod(
    const pinocchio::Model & arm, pinocchio::Data & arm_data, pinocchio::FrameIndex ee,
    const pinocchio::Model & model, pinocchio::Data & model_data, bool same_model,
    const PositionImpedanceSettings & s, const PositionImpedanceInput & in, PositionImpedanceWorkspace & ws,
    PositionImpedanceOutput & out)
  {
    // xidd*0 = -k_n (xi* - rest) - d_n xid*: NullspacePosture
    ws.a0 = -s.null_k * (in.q_cmd - in.rest) - s.null_d * in.v_cmd;
    armKinematics(arm, arm_data, ee, in.q_cmd, in.v_cmd, ws.a0, ws.kin); // acc = Jdot xid* + J xidd*0
    const auto & J = ws.kin.J;
    const Vector6 dh = in.h - in.h_d;
    const Vector6 hK = stiffnessWrench(ws.kin.wMee, in.wMdes, s.k, s.kappa);
    const Vector6 x_dd = in.acc_d + s.M_inv * (dh - s.D * (J * in.v_cmd - in.twist_d) - hK); // (2.11)
    Eigen::Matrix<double, 6, 2> rhs;
    rhs.col(0) = x_dd - ws.kin.acc;
    rhs.col(1) = s.M_inv * dh;
    if (s.dynamic_inverse) // W = Lambda_hat(xi*)^-1 J^T (3.82)
    {
      pinocchio::crba(model, model_data, in.q_cmd);
      Eigen::MatrixXd M = model_data.M;
      M.triangularView<Eigen::StrictlyLower>() = M.transpose();
      ws.W = M.partialPivLu().solve(J.transpose());
    }
    else
      ws.W = J.transpose();
    const Eigen::Matrix<double, 6, 6> JW = J * ws.W;
    const Eigen::MatrixXd Jp_rhs = ws.W * JW.partialPivLu().solve(rhs); // J^+ [x_dd - acc0, M^-1 dh]
    out.a_cmd = ws.a0 + Jp_rhs.col(0);
    // mu = xidd^d + K_P (xi* - q) + K_D (xid* - v) (2.7), xidd^d by the feed-forward mode
    if (s.feedforward == FeedForward::motion)
      ws.mu = (out.a_cmd - Jp_rhs.col(1)) + s.kp * (in.q_cmd - in.q) + s.kd * (in.v_cmd - in.v);
    else if (s.feedforward == FeedForward::full)
      ws.mu = out.a_cmd + s.kp * (in.q_cmd - in.q) + s.kd * (in.v_cmd - in.v);
    else
      ws.mu = s.kp * (in.q_cmd - in.q) + s.kd * (in.v_cmd - in.v);
    // tau = rnea_hat(q, v, mu) - J(q)^T h^d (2.5), (2.9)
    if (!s.wrench_feedforward)
      out.tau = pinocchio::rnea(model, model_data, in.q, in.v, ws.mu);
    else if (same_model)
    {
      armTorque(model, model_data, ee, in.q, in.v, ws.mu, in.h_d, ws.dyn);
      out.tau = ws.dyn.tau;
    }
    else
    {
      out.tau = pinocchio::rnea(model, model_data, in.q, in.v, ws.mu);
      armJacobian(arm, arm_data, ee, in.q, ws.kin);
      out.tau.noalias() -= ws.kin.J.transpose() * in.h_d;
    }
    // semi-implicit Euler of the commanded state: v+ = v + dt a, q+ = q + dt v+
    out.v_cmd = in.v_cmd + s.dt * out.a_cmd;
    out.q_cmd = in.q_cmd + s.dt * out.v_cmd;
  }

} // namespace coop_pin
