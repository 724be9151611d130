// One control period of position-based impedance (thesis section 2.1.2) on Pinocchio's C++ API.
//
// Knows nothing of Python: the caller owns the models, their Data and the workspace. The Python
// reference is coop_pin/control/position_impedance.py (PositionBasedImpedance.__call__, with
// NullspacePosture, stiffness_wrench of control/impedance_laws.py, joint_pd and feedback_linearization
// of control/feedback_linearization.py and the semi-implicit Euler step of sim/integrators.py);
// this file follows it step by step. Conventions (docs/architecture.md): world axes at the EE
// origin, twists [v; w], wrenches [f; t] on the EE, classical accelerations (2.32).
#pragma once

#include <Eigen/Core>

#include "coop_pin/arm_terms.hpp"

namespace coop_pin
{
  /// The feed-forward xidd^d of the joint PD (2.7): PositionBasedImpedance's `feedforward` modes
  /// (the binding's _kernels.FeedForward names them as Python does).
  enum class FeedForward : int
  {
    motion, ///< the commanded acceleration without its wrench part
    full,   ///< the whole commanded acceleration a*
    none    ///< no feed-forward
  };

  /// \brief Constant settings of one controller (PositionBasedImpedance's attributes).
  struct PositionImpedanceSettings
  {
    Eigen::Matrix<double, 6, 6> M_inv, D; ///< inverse virtual inertia and damping (2.13)-(2.14), world axes
    double k = 0., kappa = 0.;            ///< translational and rotational stiffness of (2.16)
    double kp = 0., kd = 0.;              ///< joint PD gains of (2.7), 1/s^2 and 1/s
    double null_k = 0., null_d = 0.;      ///< null-space posture -k (q* - rest) - d v* of (2.17)
    double dt = 0.;                       ///< control period, s
    FeedForward feedforward = FeedForward::motion; ///< the feed-forward mode of (2.7)
    bool dynamic_inverse = false;         ///< J^+ dynamically consistent (3.82), else Moore-Penrose
    bool wrench_feedforward = true;       ///< add tau^d = -J^T h^d (2.9)
  };

  /// \brief What one period reads besides the settings: measurement, setpoint, commanded state.
  struct PositionImpedanceInput
  {
    Eigen::Ref<const Eigen::VectorXd> q, v; ///< measured joints, rad and rad/s
    Eigen::Ref<const Eigen::VectorXd> h;    ///< wrist F/T reading, wrench on the EE (6)
    const pinocchio::SE3 & wMdes;           ///< desired EE placement x^d
    Eigen::Ref<const Eigen::VectorXd> twist_d, acc_d, h_d; ///< desired twist, acceleration, EE wrench (6 each)
    Eigen::Ref<const Eigen::VectorXd> q_cmd, v_cmd, rest;  ///< commanded joint state xi*, xid*; posture
  };

  /// \brief Result of one period.
  struct PositionImpedanceOutput
  {
    Eigen::VectorXd tau;          ///< joint torques (2.5), N m
    Eigen::VectorXd a_cmd;        ///< commanded joint acceleration xidd* (2.17)
    Eigen::VectorXd q_cmd, v_cmd; ///< commanded joint state after the period (semi-implicit Euler)
  };

  /// \brief Scratch of one controller: kinematics at the commanded state, the dynamic model's terms.
  struct PositionImpedanceWorkspace
  {
    PositionImpedanceWorkspace(const pinocchio::Model & arm, const pinocchio::Model & model);

    ArmTerms kin, dyn;
    Eigen::VectorXd a0, mu;
    Eigen::MatrixXd W; ///< J^+ = W (J W)^-1: W = J^T or Lambda^-1 J^T
  };

  ///
  /// \brief One period of PositionBasedImpedance: impedance (2.11) at the commanded pose, its
  ///        joint acceleration (2.17), feedback linearization (2.5) with the PD law (2.7) on the
  ///        dynamic model, and the semi-implicit Euler step of the commanded joint state.
  ///
  /// \param[in] arm, arm_data, ee  the controller's kinematic model, its Data and EE frame.
  /// \param[in] model, model_data  the dynamic model (Lambda_hat, Gamma_hat); may be arm itself.
  /// \param[in] same_model  model is arm (then J(q) for tau^d comes from the torque pass).
  ///
  void positionImpedancePeriod(
    const pinocchio::Model & arm,
    pinocchio::Data & arm_data,
    pinocchio::FrameIndex ee,
    const pinocchio::Model & model,
    pinocchio::Data & model_data,
    bool same_model,
    const PositionImpedanceSettings & settings,
    const PositionImpedanceInput & in,
    PositionImpedanceWorkspace & ws,
    PositionImpedanceOutput & out);

  ///
  /// \brief Geometrically consistent stiffness h^K(x, x^d) of (2.16), control/impedance_laws.py's
  ///        stiffness_wrench: [k (p - p^d); 2 kappa Delta eta Delta eps] with
  ///        Delta q = q (q^d)^-1, Delta eta >= 0.
  ///
  Eigen::Matrix<double, 6, 1>
  stiffnessWrench(const pinocchio::SE3 & wMee, const pinocchio::SE3 & wMdes, double k, double kappa);

} // namespace coop_pin
