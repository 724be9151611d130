// The coordinator's per-period setpoints (coordinator.hpp).
#include "coop_pin/coordinator.hpp"

namespace coop_pin
{
  void coordinatorSetpoints(
    const CoordinatorConstants & c, const pinocchio::SE3 & wMo, const Eigen::Ref<const Eigen::VectorXd> & twist_o,
    const Eigen::Ref<const Eigen::VectorXd> & acc_o, CoordinatorSetpoints & out)
  {
    const Eigen::Index N = c.o_r.rows();
    const Eigen::Matrix3d & R = wMo.rotation();
    const Eigen::Vector3d w = twist_o.tail<3>(), dw = acc_o.tail<3>();
    // h_o^d = M_o xdd_o^d + C_o xd_o^d + h_g (2.25), (2.26): desired_object_wrench
    const Eigen::Matrix3d I_w = R * c.inertia * R.transpose();
    Eigen::Matrix<double, 6, 1> x; // h_o^d in object axes: [R^T f; R^T t]
    x.head<3>() = R.transpose() * (c.mass * (acc_o.head<3>() - c.gravity));
    x.tail<3>() = R.transpose() * (I_w * dw + w.cross(I_w * w));
    const Eigen::VectorXd h_bar_o = c.pinv_o * x; // G_o^+ (3.28), object axes
    out.poses.resize(std::size_t(N));
    out.twist.resize(N, 6);
    out.acc.resize(N, 6);
    out.wrench.resize(N, 6);
    for (Eigen::Index i = 0; i < N; ++i)
    {
      const Eigen::Vector3d r = R * c.o_r.row(i).transpose(); // world-axes ^o r_i
      out.wrench.row(i).head<3>() = -(R * h_bar_o.segment<3>(6 * i)).transpose(); // h_i^d = -h_bar_i (2.42)
      out.wrench.row(i).tail<3>() = -(R * h_bar_o.segment<3>(6 * i + 3)).transpose();
      if (c.h_int_o.rows() == N) // + A^T z (3.84), rotated to world axes
      {
        out.wrench.row(i).head<3>() += (R * c.h_int_o.row(i).head<3>().transpose()).transpose();
        out.wrench.row(i).tail<3>() += (R * c.h_int_o.row(i).tail<3>().transpose()).transpose();
      }
      const Eigen::Vector3d w_r = w.cross(r);
      out.twist.row(i).head<3>() = (twist_o.head<3>() + w_r).transpose();                 // (2.31)
      out.twist.row(i).tail<3>() = w.transpose();
      out.acc.row(i).head<3>() = (acc_o.head<3>() + dw.cross(r) + w.cross(w_r)).transpose(); // (2.32)
      out.acc.row(i).tail<3>() = dw.transpose();
      out.poses[std::size_t(i)] = pinocchio::SE3(R * c.o_R[std::size_t(i)],
                                                 wMo.translation() + r + c.offsets.row(i).transpose()); // (3.32)
    }
  }

} // namespace coop_pin
