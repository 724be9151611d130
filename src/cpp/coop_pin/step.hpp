// One Simulator step of the closed chain in one call: semi-implicit Euler or RK4 on (q, v) with
// the Gauss solve (gauss.hpp) at every stage, Baumgarte terms, and the projection onto the
// constraint manifold (positions of arms 2..N by the damped least squares of
// coop_pin/model/ik.py, velocities by the kinetic-energy projection of
// ClosedChain.project_velocity). The Python reference is coop_pin/sim/simulator.py
// (Simulator.step with the Python solver); tests/test_compiled.py compares the two.
#pragma once

#include "coop_pin/gauss.hpp"

namespace coop_pin
{
  /// \brief What a step does besides the dynamics (coop_pin.sim.simulator.Simulator's options).
  struct StepOptions
  {
    bool rk4 = true;            ///< classical RK4 (4 solves), else semi-implicit Euler (1 solve)
    bool project = true;        ///< project q (arms 2..N) and v onto the grasps after the step
    double project_tol = 1e-13; ///< IK stops when ||log6(desMee_i)||_2 <= this (m and rad mixed)
    int max_iter = 10;          ///< IK steps per arm
    double mu0 = 0., mu_scale = 0.; ///< LM damping mu0 + mu_scale ||e||^2: coop_pin.model.ik's MU0, MU_SCALE
  };

  /// \brief Result of one step: the state after it and the dynamics at its start.
  struct StepResult
  {
    Eigen::VectorXd q, v; ///< stacked state after the step
    GaussResult first;    ///< the first stage, at the start state
    int status = 0;       ///< GaussStatus bits of any stage or of the velocity projection
  };

  /// \brief Scratch of a step: the solver's and the stage vectors.
  struct StepWorkspace
  {
    StepWorkspace(const pinocchio::Model & model, const ChainConstants & chain);

    GaussWorkspace gauss;
    GaussResult stage;
    Eigen::VectorXd k2v, k3v, k4v, qs, vs, k2q, k3q, k4q;
  };

  ///
  /// \brief Advances stacked (q, v) by dt with tau and the object wrench held (Simulator.step).
  ///
  /// With status != 0 (an arm to check for regularity, or a matrix that could not be factored)
  /// the caller must redo the step with the Python path, which decides and raises.
  ///
  void simulatorStep(
    const pinocchio::Model & model,
    pinocchio::Data & data,
    const ChainConstants & chain,
    const GaussOptions & gauss,
    const StepOptions & options,
    const Eigen::Ref<const Eigen::VectorXd> & q,
    const Eigen::Ref<const Eigen::VectorXd> & v,
    const Eigen::Ref<const Eigen::VectorXd> & tau,
    double dt,
    StepWorkspace & ws,
    StepResult & res);

} // namespace coop_pin
