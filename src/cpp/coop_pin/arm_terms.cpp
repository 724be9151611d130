// The per-period terms of one arm's controller (arm_terms.hpp).
#include "coop_pin/arm_terms.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace coop_pin
{
  namespace
  {
    constexpr auto LWA = pinocchio::LOCAL_WORLD_ALIGNED;
  } // namespace

  ArmTerms::ArmTerms(const pinocchio::Model & model)
  : J(Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, model.nv))
  , acc(Eigen::Matrix<double, 6, 1>::Zero())
  , M(Eigen::MatrixXd::Zero(model.nv, model.nv))
  , nle(Eigen::VectorXd::Zero(model.nv))
  , tau(Eigen::VectorXd::Zero(model.nv))
  {
  }

  void armKinematics(
    const pinocchio::Model & model, pinocchio::Data & data, pinocchio::FrameIndex ee,
    const Eigen::Ref<const Eigen::VectorXd> & q, const Eigen::Ref<const Eigen::VectorXd> & v,
    const Eigen::Ref<const Eigen::VectorXd> & a, ArmTerms & out)
  {
    pinocchio::forwardKinematics(model, data, q, v, a);
    out.wMee = pinocchio::updateFramePlacement(model, data, ee);
    pinocchio::computeJointJacobians(model, data); // at the placements of the pass above
    out.J.setZero();
    pinocchio::getFrameJacobian(model, data, ee, LWA, out.J);
    out.acc = pinocchio::getFrameClassicalAcceleration(model, data, ee, LWA).toVector();
  }

  void armDynamicsTerms(
    const pinocchio::Model & model, pinocchio::Data & data, pinocchio::FrameIndex ee,
    const Eigen::Ref<const Eigen::VectorXd> & q, const Eigen::Ref<const Eigen::VectorXd> & v, ArmTerms & out)
  {
    armKinematics(model, data, ee, q, v, Eigen::VectorXd::Zero(model.nv), out);
    pinocchio::crba(model, data, q);                     // upper triangle only (docs/pinocchio.md)
    out.M = data.M;
    out.M.triangularView<Eigen::StrictlyLower>() = out.M.transpose();
    out.nle = pinocchio::nonLinearEffects(model, data, q, v);
  }

  void armTorque(
    const pinocchio::Model & model, pinocchio::Data & data, pinocchio::FrameIndex ee,
    const Eigen::Ref<const Eigen::VectorXd> & q, const Eigen::Ref<const Eigen::VectorXd> & v,
    const Eigen::Ref<const Eigen::VectorXd> & mu, const Eigen::Ref<const Eigen::VectorXd> & h_d, ArmTerms & out)
  {
    armJacobian(model, data, ee, q, out);
    out.tau = pinocchio::rnea(model, data, q, v, mu);   // Lambda mu + Gamma in one pass
    out.tau.noalias() -= out.J.transpose() * h_d;
  }

  void armJacobian(
    const pinocchio::Model & model, pinocchio::Data & data, pinocchio::FrameIndex ee,
    const Eigen::Ref<const Eigen::VectorXd> & q, ArmTerms & out)
  {
    // computeJointJacobians + getFrameJacobian is computeFrameJacobian's result; the library holds the
    // former compiled for a Ref configuration, the latter only for a plain VectorXd (a Ref would
    // compile the whole Jacobian algorithm into this unit again).
    pinocchio::computeJointJacobians(model, data, q);
    out.J.setZero();
    pinocchio::getFrameJacobian(model, data, ee, LWA, out.J);
  }

} // namespace coop_pin
