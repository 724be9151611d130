// The object-level coordinator's per-period setpoints (thesis Fig. 3.5) in C++ on Eigen and
// Pinocchio's SE3. Knows nothing of Python. The Python reference is
// coop_pin/control/coordination.py (ObjectCoordinator.__call__ with the Moore-Penrose load
// distribution, outside a start blend); this file follows it step by step. World axes; wrenches
// on the end effectors; classical accelerations (2.32).
#pragma once

#include <vector>

#include <Eigen/Core>

#include <pinocchio/spatial.hpp>

namespace coop_pin
{
  /// \brief The coordinator's constants: its object model and grasp estimates, as
  ///        ObjectCoordinator holds them after start().
  struct CoordinatorConstants
  {
    double mass = 0.;                                  ///< object mass, kg
    Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero(); ///< object inertia at the COM, object axes
    Eigen::Vector3d gravity = Eigen::Vector3d::Zero(); ///< world gravity, m/s^2
    Eigen::MatrixXd o_r;      ///< N x 3: grasp vectors ^o r_i, object axes, m
    std::vector<Eigen::Matrix3d> o_R; ///< oR_i: EE orientations in the object frame
    Eigen::MatrixXd offsets;  ///< N x 3: the constants c_i of the anchored setpoints (3.32), m
    Eigen::MatrixXd pinv_o;   ///< 6N x 6: G_o^+ (3.28) of the object-axes grasps
    Eigen::MatrixXd h_int_o;  ///< N x 6: A^T z (3.84) in object axes, or 0 x 6 for none
  };

  /// \brief Setpoints of the N arms at one instant; arm i's row of the N x 6 arrays.
  struct CoordinatorSetpoints
  {
    std::vector<pinocchio::SE3> poses;                    ///< wMee_i^d
    Eigen::Matrix<double, Eigen::Dynamic, 6> twist, acc;  ///< EE twists (2.31), classical accelerations (2.32)
    Eigen::Matrix<double, Eigen::Dynamic, 6> wrench;      ///< h_i^d on EE i (3.16), (2.42), with A^T z
  };

  ///
  /// \brief From the desired object state to every arm's setpoint: inverse object dynamics (2.25)
  ///        with (2.26), the load distribution h_bar = G^+ h_o^d (3.16) by the object-axes G_o^+,
  ///        h_i^d = -h_bar_i (2.42) plus A^T z, and the kinematic coordination (2.31), (2.32), (3.32).
  ///
  /// \param[in] wMo  desired object placement; twist_o, acc_o its twist and classical
  ///                 acceleration at the COM, world axes.
  ///
  void coordinatorSetpoints(
    const CoordinatorConstants & c,
    const pinocchio::SE3 & wMo,
    const Eigen::Ref<const Eigen::VectorXd> & twist_o,
    const Eigen::Ref<const Eigen::VectorXd> & acc_o,
    CoordinatorSetpoints & out);

} // namespace coop_pin
