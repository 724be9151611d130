// The model terms one arm's controller needs each control period, on Pinocchio's C++ API.
//
// Knows nothing of Python: the caller owns the arm's model, its Data and an ArmTerms record,
// so nothing is global and two controllers (or two threads) never share scratch. The Python
// reference is coop_pin/model/arm.py (Arm.ee_state, Arm.jacobian, Arm.joint_inertia,
// Arm.nonlinear_effects) and coop_pin/control/feedback_linearization.py (feedback_linearization);
// this file makes the same Pinocchio calls in the same order. Conventions (docs/architecture.md):
// the arm's model is rooted in the world, so LOCAL_WORLD_ALIGNED quantities are world axes at the
// EE origin; twists [v; w], wrenches [f; t] on the EE, classical accelerations (2.32).
#pragma once

#include <Eigen/Core>

#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>

namespace coop_pin
{
  /// \brief One arm's terms at one state; what is not asked for keeps its last value.
  struct ArmTerms
  {
    pinocchio::SE3 wMee = pinocchio::SE3::Identity();  ///< EE placement in the world (2.1)
    Eigen::Matrix<double, 6, Eigen::Dynamic> J;        ///< geometric Jacobian (2.3), 6 x nv, [v; w]
    Eigen::Matrix<double, 6, 1> acc;                   ///< classical EE acceleration J a + Jdot v (2.32)
    Eigen::MatrixXd M;                                 ///< joint-space inertia Lambda (2.4), nv x nv, symmetric
    Eigen::VectorXd nle;                               ///< Gamma(q, v) of (2.4): Coriolis, centrifugal, gravity, N m
    Eigen::VectorXd tau;                               ///< torques of armTorque, N m

    explicit ArmTerms(const pinocchio::Model & model);
  };

  ///
  /// \brief EE placement, Jacobian and classical acceleration from one forward-kinematics pass
  ///        at (q, v, a): Arm.ee_state.
  ///
  /// \param[in] ee  the EE frame's index in model.
  /// \param[out] out  wMee, J (6 x nv, world axes) and acc = J a + Jdot v (6).
  ///
  void armKinematics(
    const pinocchio::Model & model,
    pinocchio::Data & data,
    pinocchio::FrameIndex ee,
    const Eigen::Ref<const Eigen::VectorXd> & q,
    const Eigen::Ref<const Eigen::VectorXd> & v,
    const Eigen::Ref<const Eigen::VectorXd> & a,
    ArmTerms & out);

  ///
  /// \brief armKinematics at (q, v, 0), so acc = Jdot v, plus Lambda(q) (crba, symmetrized) and
  ///        Gamma(q, v) (nonLinearEffects): all the terms of a task-space law at one state.
  ///
  void armDynamicsTerms(
    const pinocchio::Model & model,
    pinocchio::Data & data,
    pinocchio::FrameIndex ee,
    const Eigen::Ref<const Eigen::VectorXd> & q,
    const Eigen::Ref<const Eigen::VectorXd> & v,
    ArmTerms & out);

  ///
  /// \brief Feedback linearization (2.5) with the feed-forward of an expected EE wrench (2.9):
  ///        tau = rnea(q, v, mu) - J(q)^T h_d = Lambda mu + Gamma - J^T h_d.
  ///
  /// \param[in] h_d  expected wrench on the EE (6), world axes at the EE origin, N and N m.
  /// \param[out] out  tau (nv) and J (6 x nv) at q.
  ///
  void armTorque(
    const pinocchio::Model & model,
    pinocchio::Data & data,
    pinocchio::FrameIndex ee,
    const Eigen::Ref<const Eigen::VectorXd> & q,
    const Eigen::Ref<const Eigen::VectorXd> & v,
    const Eigen::Ref<const Eigen::VectorXd> & mu,
    const Eigen::Ref<const Eigen::VectorXd> & h_d,
    ArmTerms & out);

  ///
  /// \brief Geometric Jacobian (2.3) at q (world axes, at the EE origin): Arm.jacobian.
  ///
  void armJacobian(
    const pinocchio::Model & model,
    pinocchio::Data & data,
    pinocchio::FrameIndex ee,
    const Eigen::Ref<const Eigen::VectorXd> & q,
    ArmTerms & out);

} // namespace coop_pin
