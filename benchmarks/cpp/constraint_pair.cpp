// C++ timing loops of benchmarks/bench_derivatives.py (module _bench_pair, built by that script
// into a temporary folder with the extension's flags; never part of the package).
//
// Both loops take the very objects Python built (pinocchio's converters): Pinocchio's
// constraintDynamics + computeConstraintDynamicsDerivatives pair on the pinocchio method's chain
// (arms + free-flyer object, one LOCAL CONTACT_6D RigidConstraintModel per grasp), and the bare
// coop_pin::gaussDerivatives on the stacked arms, so that the two C++ numbers are side by side
// in one run. Each returns the CPU time of this process per call (us) of `number` calls.
#include <ctime>
#include <vector>

#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include <pinocchio/algorithm/constrained-dynamics-derivatives.hpp>
#include <pinocchio/algorithm/constrained-dynamics.hpp>

#include "coop_pin/derivatives.hpp"

namespace bp = boost::python;

namespace
{
  using Constraints = std::vector<pinocchio::RigidConstraintModel>;
  using ConstraintDatas = std::vector<pinocchio::RigidConstraintData>;

  double cpuSeconds()
  {
    timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
  }

  template<typename Call>
  double usPerCall(int number, Call && call)
  {
    const double t0 = cpuSeconds();
    for (int k = 0; k < number; ++k)
      call();
    return 1e6 * (cpuSeconds() - t0) / number;
  }

  /// The pair as bench_derivatives.pinocchio_calls calls it from Python, its own Data and constraint datas.
  double pairUs(
    const pinocchio::Model & model, const Constraints & cmodels, const Eigen::VectorXd & q, const Eigen::VectorXd & v,
    const Eigen::VectorXd & tau, double mu, double accuracy, int max_iter, int number)
  {
    pinocchio::Data data(model);
    ConstraintDatas cdatas;
    for (const auto & cm : cmodels)
      cdatas.emplace_back(cm);
    pinocchio::initConstraintDynamics(model, data, cmodels, cdatas);
    pinocchio::ProximalSettings settings(accuracy, mu, max_iter);
    return usPerCall(number, [&] {
      pinocchio::constraintDynamics(model, data, q, v, tau, cmodels, cdatas, settings);
      pinocchio::computeConstraintDynamicsDerivatives(model, data, cmodels, cdatas, settings);
    });
  }

  /// gaussDerivatives on the stacked arms (the chain as coop_pin.dynamics.compiled.kernel_for passes it).
  double kernelUs(
    const pinocchio::Model & model, const bp::list & ee_frames, int object_frame, const bp::list & nv,
    const Eigen::MatrixXd & grasps, double mass, const Eigen::Matrix3d & inertia, const Eigen::Vector3d & gravity,
    const Eigen::VectorXd & tol, const Eigen::VectorXd & q, const Eigen::VectorXd & v, const Eigen::VectorXd & tau, int number)
  {
    coop_pin::ChainConstants chain;
    for (Eigen::Index i = 0, offset = 0; i < bp::len(ee_frames); ++i)
    {
      const long n = bp::extract<long>(nv[i]);
      chain.ee_frames.push_back(bp::extract<long>(ee_frames[i]));
      chain.offset.push_back(offset);
      chain.nv.push_back(n);
      offset += n;
      const Eigen::Matrix4d H = grasps.block<4, 4>(4 * i, 0);
      chain.grasps.emplace_back(H.topLeftCorner<3, 3>(), H.topRightCorner<3, 1>());
      chain.singular_tol2.push_back(tol[i] * tol[i]);
    }
    chain.object_frame = static_cast<pinocchio::FrameIndex>(object_frame);
    chain.mass = mass;
    chain.inertia = inertia;
    chain.gravity = gravity;
    pinocchio::Data data(model);
    coop_pin::GaussWorkspace ws(model, chain);
    coop_pin::DerivativesWorkspace dws(model, chain);
    coop_pin::DerivativesResult res;
    const coop_pin::GaussOptions options;
    return usPerCall(number, [&] { coop_pin::gaussDerivatives(model, data, chain, options, q, v, tau, ws, dws, res); });
  }
} // namespace

BOOST_PYTHON_MODULE(_bench_pair)
{
  bp::import("pinocchio"); // the converters of pinocchio.Model and StdVec_RigidConstraintModel
  eigenpy::enableEigenPy();
  bp::def("pair_us", &pairUs,
          "(model, cmodels, q, v, tau, mu, accuracy, max_iter, number) -> CPU us per constraintDynamics + "
          "computeConstraintDynamicsDerivatives call");
  bp::def("kernel_us", &kernelUs,
          "(model, ee_frames, object_frame, nv, grasps, mass, inertia, gravity, singular_tol, q, v, tau, number) -> CPU us per "
          "gaussDerivatives call");
}
