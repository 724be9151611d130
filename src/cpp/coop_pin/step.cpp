// Implementation of step.hpp.
#include "coop_pin/step.hpp"

#include <cmath>

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>

namespace coop_pin
{
  namespace
  {
    using CRef = Eigen::Ref<const Eigen::VectorXd>;

    /// Integrator stages (coop_pin.sim.integrators): RK4 on (q, v), or semi-implicit Euler.
    void integrate(
      const pinocchio::Model & model, pinocchio::Data & data, const ChainConstants & chain,
      const GaussOptions & gauss, const StepOptions & opt, const CRef & q, const CRef & v, const CRef & tau,
      double dt, StepWorkspace & ws, StepResult & res)
    {
      const Eigen::VectorXd & k1v = res.first.ddq;
      if (!opt.rk4)
      {
        res.v = v + dt * k1v;
        res.q = q + dt * res.v;
        return;
      }
      auto stage = [&](const Eigen::VectorXd & qs, const Eigen::VectorXd & vs, Eigen::VectorXd & kv) {
        gaussDynamics(model, data, chain, gauss, qs, vs, tau, ws.gauss, ws.stage);
        res.status |= ws.stage.status;
        kv = ws.stage.ddq;
      };
      ws.k2q = v + 0.5 * dt * k1v;
      ws.qs = q + 0.5 * dt * v;
      stage(ws.qs, ws.k2q, ws.k2v);
      ws.k3q = v + 0.5 * dt * ws.k2v;
      ws.qs = q + 0.5 * dt * ws.k2q;
      stage(ws.qs, ws.k3q, ws.k3v);
      ws.k4q = v + dt * ws.k3v;
      ws.qs = q + dt * ws.k3q;
      stage(ws.qs, ws.k4q, ws.k4v);
      res.q = q + dt / 6 * (v + 2 * ws.k2q + 2 * ws.k3q + ws.k4q);
      res.v = v + dt / 6 * (k1v + 2 * ws.k2v + 2 * ws.k3v + ws.k4v);
    }

    /// Arms 2..N onto wMo oMee_i (wMo from arm 1, which is kept): the Levenberg-Marquardt
    /// iteration of coop_pin.model.ik._lm_run on log6(desMee) with J = Jlog6(desMee) J_LOCAL,
    /// dq = -J^T (J J^T + mu I)^-1 e, without clipping; the arms iterate side by side, each on its own q_i.
    void projectPosition(
      const pinocchio::Model & model, pinocchio::Data & data, const ChainConstants & chain, const StepOptions & opt,
      Eigen::VectorXd & q, GaussWorkspace & ws)
    {
      Matrix6x & J_full = ws.J_full;
      pinocchio::SE3 wMo;
      std::vector<bool> done(chain.arms(), false);
      done[0] = true;
      for (int it = 0; it <= opt.max_iter; ++it)
      {
        if (ws.passes.active) // placements and world Jacobian columns, as computeJointJacobians
          detail::revoluteKinematics(model, data, ws.passes, q);
        else
          pinocchio::computeJointJacobians(model, data, q);
        if (it == 0) // arm 1 is kept: the object pose is that of the start
          wMo = pinocchio::updateFramePlacement(model, data, chain.object_frame);
        bool all = true;
        for (std::size_t i = 1; i < chain.arms(); ++i)
        {
          if (done[i])
            continue;
          const pinocchio::SE3 desMee = (wMo * chain.grasps[i]).actInv(
            pinocchio::updateFramePlacement(model, data, chain.ee_frames[i]));
          const Vector6 err = pinocchio::log6(desMee).toVector();
          const double residual = err.norm();
          if (residual <= opt.project_tol || it == opt.max_iter)
          {
            done[i] = true;
            continue;
          }
          all = false;
          Matrix6 Jlog;
          pinocchio::Jlog6(desMee, Jlog);
          J_full.setZero();
          pinocchio::getFrameJacobian(model, data, chain.ee_frames[i], pinocchio::LOCAL, J_full);
          const Matrix6x J = Jlog * J_full.middleCols(chain.offset[i], chain.nv[i]);
          const Matrix6 A = J * J.transpose()
                            + (opt.mu0 + opt.mu_scale * residual * residual) * Matrix6::Identity();
          q.segment(chain.offset[i], chain.nv[i]) -= J.transpose() * A.llt().solve(err);
        }
        if (all)
          return;
      }
    }

    /// Velocities nearest v (kinetic-energy metric) that respect the grasps (ClosedChain.project_velocity):
    /// with M_i, G_i at q and the object twist t_g from arm 1's v, the minimizer is
    ///   t = (M_o + sum G_i M_i G_i^T)^-1 (M_o t_g + sum_i G_i M_i J_i v_i),
    ///   v_i <- v_i + Lambda_i^-1 J_i^T M_i (G_i^T t - J_i v_i)
    /// (the Lagrange conditions of that problem; the Python reference solves its KKT densely).
    void projectVelocity(
      const pinocchio::Model & model, pinocchio::Data & data, const ChainConstants & chain, const CRef & q,
      Eigen::VectorXd & v, GaussWorkspace & ws, GaussResult & scratch, int & status)
    {
      scratch.status = 0;
      scratch.flagged.clear();
      detail::chainPasses(model, data, ws.passes, q, v);
      const pinocchio::SE3 & wMo = pinocchio::updateFramePlacement(model, data, chain.object_frame);
      const Vector6 t_g = pinocchio::getFrameVelocity(model, data, chain.object_frame, pinocchio::LOCAL_WORLD_ALIGNED)
                            .toVector();
      const Matrix6 M_o = detail::objectInertia(chain, wMo.rotation());
      Matrix6 K = M_o;
      Vector6 rhs = M_o * t_g;
      for (std::size_t i = 0; i < chain.arms(); ++i)
      {
        detail::eeTerms(model, data, chain, i, ws);
        detail::armInertias(data, chain, i, ws, scratch);
        ws.r[i] = wMo.rotation() * chain.grasps[i].translation();
        detail::addGraspCongruence(ws.r[i], ws.M[i], K);
        ws.b.col(i) = ws.J[i] * v.segment(chain.offset[i], chain.nv[i]); // J_i v_i
        rhs += detail::graspAct(ws.r[i], ws.M[i] * ws.b.col(i));
      }
      status |= scratch.status;
      Eigen::LLT<Matrix6> llt(K);
      if (llt.info() != Eigen::Success)
      {
        status |= OBJECT_NOT_SPD;
        return;
      }
      const Vector6 t = llt.solve(rhs);
      for (std::size_t i = 0; i < chain.arms(); ++i)
        detail::addJointResponse(chain, i, ws, ws.M[i] * (detail::graspTransposeAct(ws.r[i], t) - ws.b.col(i)), v);
    }
  } // namespace

  StepWorkspace::StepWorkspace(const pinocchio::Model & model, const ChainConstants & chain)
  : gauss(model, chain)
  {
  }

  void simulatorStep(
    const pinocchio::Model & model,
    pinocchio::Data & data,
    const ChainConstants & chain,
    const GaussOptions & gauss,
    const StepOptions & options,
    const CRef & q,
    const CRef & v,
    const CRef & tau,
    double dt,
    StepWorkspace & ws,
    StepResult & res)
  {
    gaussDynamics(model, data, chain, gauss, q, v, tau, ws.gauss, res.first);
    res.status = res.first.status;
    if (res.status)
      return;
    integrate(model, data, chain, gauss, options, q, v, tau, dt, ws, res);
    if (res.status || !options.project)
      return;
    projectPosition(model, data, chain, options, res.q, ws.gauss);
    projectVelocity(model, data, chain, res.q, res.v, ws.gauss, ws.stage, res.status);
  }
} // namespace coop_pin
