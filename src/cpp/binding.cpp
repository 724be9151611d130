// Thin boost.python binding of the kernels in coop_pin/ (module coop_pin.dynamics._core).
//
// Functions take the very pinocchio.Model Python holds (pinocchio's own converters, registered
// by `import pinocchio`) and numpy arrays through eigenpy. A GaussKernel owns a copy of the
// model, its Data and its workspace: one kernel per system and thread, nothing shared.
#include <cstring>
#include <stdexcept>
#include <string>

#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include "coop_pin/arm_terms.hpp"
#include "coop_pin/coordinator.hpp"
#include "coop_pin/gauss.hpp"
#include "coop_pin/position_impedance.hpp"
#include "coop_pin/step.hpp"

namespace bp = boost::python;

namespace
{
  /// Releases the GIL for the lifetime of the object (the kernels touch no Python object).
  struct NoGil
  {
    NoGil() : state(PyEval_SaveThread()) {}
    ~NoGil() { PyEval_RestoreThread(state); }
    PyThreadState * state;
  };

  /// Copies a list (or tuple) of N one-dimensional float64 buffers of lengths nv_i into x; false
  /// for anything else or a non-finite entry (the caller then runs the Python checks and conversions).
  bool readArms(PyObject * seq, const std::vector<Eigen::Index> & nv, Eigen::VectorXd & x)
  {
    if (!(PyList_Check(seq) || PyTuple_Check(seq)) || PySequence_Fast_GET_SIZE(seq) != Py_ssize_t(nv.size()))
      return false;
    Eigen::Index o = 0;
    for (std::size_t i = 0; i < nv.size(); ++i)
    {
      Py_buffer view;
      if (PyObject_GetBuffer(PySequence_Fast_GET_ITEM(seq, i), &view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0)
      {
        PyErr_Clear();
        return false;
      }
      const std::string format = view.format ? view.format : "";
      const bool ok = view.ndim == 1 && view.itemsize == 8 && view.shape[0] == nv[i]
                      && (format == "d" || format == "<d" || format == "=d");
      if (ok)
        std::memcpy(x.data() + o, view.buf, sizeof(double) * std::size_t(nv[i]));
      PyBuffer_Release(&view);
      if (!ok)
        return false;
      o += nv[i];
    }
    return x.allFinite();
  }

  coop_pin::ChainConstants chainConstants(
    const bp::list & ee_frames, int object_frame, const bp::list & nv, const Eigen::MatrixXd & grasps,
    double mass, const Eigen::MatrixXd & inertia, const Eigen::VectorXd & gravity, const Eigen::VectorXd & tol)
  {
    coop_pin::ChainConstants c;
    Eigen::Index offset = 0;
    for (bp::ssize_t i = 0; i < bp::len(ee_frames); ++i)
    {
      c.ee_frames.push_back(bp::extract<pinocchio::FrameIndex>(ee_frames[i]));
      c.nv.push_back(bp::extract<Eigen::Index>(nv[i]));
      c.offset.push_back(offset);
      offset += c.nv.back();
      const Eigen::Matrix4d H = grasps.block<4, 4>(4 * i, 0);
      c.grasps.emplace_back(H.topLeftCorner<3, 3>(), H.topRightCorner<3, 1>());
      c.singular_tol2.push_back(tol[i] * tol[i]);
    }
    c.object_frame = static_cast<pinocchio::FrameIndex>(object_frame);
    c.mass = mass;
    c.inertia = inertia;
    c.gravity = gravity;
    return c;
  }

  coop_pin::GaussOptions options(double alpha, double beta, bool baumgarte, const Eigen::VectorXd & wrench)
  {
    coop_pin::GaussOptions o;
    o.baumgarte = baumgarte;
    o.alpha = alpha;
    o.beta = beta;
    o.has_object_wrench = wrench.size() == 6;
    if (o.has_object_wrench)
      o.object_wrench = wrench;
    return o;
  }

  /// The fixed options of a Simulator's steps, converted once (not at every step).
  struct StepSettings
  {
    coop_pin::GaussOptions gauss;
    coop_pin::StepOptions step;
  };

  StepSettings stepSettings(
    bool rk4, bool project, double project_tol, int max_iter, double mu0, double mu_scale, double alpha, double beta,
    bool baumgarte)
  {
    StepSettings s;
    s.gauss = options(alpha, beta, baumgarte, Eigen::VectorXd());
    s.step.rk4 = rk4;
    s.step.project = project;
    s.step.project_tol = project_tol;
    s.step.max_iter = max_iter;
    s.step.mu0 = mu0;
    s.step.mu_scale = mu_scale;
    return s;
  }

  class GaussKernel
  {
  public:
    GaussKernel(
      const pinocchio::Model & model, const bp::list & ee_frames, int object_frame, const bp::list & nv,
      const Eigen::MatrixXd & grasps, double mass, const Eigen::MatrixXd & inertia,
      const Eigen::VectorXd & gravity, const Eigen::VectorXd & tol)
    : model_(model)
    , data_(model_)
    , q_(model.nv)
    , v_(model.nv)
    , tau_(model.nv)
    , chain_(chainConstants(ee_frames, object_frame, nv, grasps, mass, inertia, gravity, tol))
    , ws_(model_, chain_)
    , step_ws_(model_, chain_)
    {
    }

    bp::tuple solve(
      const Eigen::VectorXd & q, const Eigen::VectorXd & v, const Eigen::VectorXd & tau, double alpha,
      double beta, bool baumgarte, const Eigen::VectorXd & wrench)
    {
      {
        NoGil release;
        coop_pin::gaussDynamics(model_, data_, chain_, options(alpha, beta, baumgarte, wrench), q, v, tau, ws_,
                                res_);
      }
      return result(res_);
    }

    /// solve() on per-arm lists of float64 arrays, read without conversion; None if they are not
    /// exactly that (then the caller checks and stacks them in Python).
    bp::object solveArms(
      const bp::object & q, const bp::object & v, const bp::object & tau, double alpha, double beta,
      bool baumgarte, const Eigen::VectorXd & wrench)
    {
      if (!(readArms(q.ptr(), chain_.nv, q_) && readArms(v.ptr(), chain_.nv, v_)
            && readArms(tau.ptr(), chain_.nv, tau_)))
        return bp::object();
      return solve(q_, v_, tau_, alpha, beta, baumgarte, wrench);
    }

    /// One Simulator step (step.hpp) -> (q_next, v_next, solve() tuple of the first stage, status).
    bp::tuple step(
      const Eigen::VectorXd & q, const Eigen::VectorXd & v, const Eigen::VectorXd & tau, double dt,
      const StepSettings & settings, const Eigen::VectorXd & wrench)
    {
      coop_pin::GaussOptions gauss = settings.gauss;
      gauss.has_object_wrench = wrench.size() == 6;
      if (gauss.has_object_wrench)
        gauss.object_wrench = wrench;
      {
        NoGil release;
        coop_pin::simulatorStep(model_, data_, chain_, gauss, settings.step, q, v, tau, dt, step_ws_, step_);
      }
      return bp::make_tuple(step_.q, step_.v, result(step_.first), step_.status);
    }

    /// step() on per-arm lists of float64 arrays, read without conversion; None if they are not exactly that.
    bp::object stepArms(
      const bp::object & q, const bp::object & v, const bp::object & tau, double dt, const StepSettings & settings,
      const Eigen::VectorXd & wrench)
    {
      if (!(readArms(q.ptr(), chain_.nv, q_) && readArms(v.ptr(), chain_.nv, v_)
            && readArms(tau.ptr(), chain_.nv, tau_)))
        return bp::object();
      return step(q_, v_, tau_, dt, settings, wrench);
    }

    static bp::tuple result(const coop_pin::GaussResult & r)
    {
      bp::list flagged;
      for (int i : r.flagged)
        flagged.append(i);
      const Eigen::MatrixXd h = r.h.transpose(), a = r.a.transpose();
      const Eigen::VectorXd a_o = r.a_o, h_o = r.h_o;
      const Eigen::MatrixXd K = r.K;
      return bp::make_tuple(r.ddq, a_o, h, h_o, a, K, r.status, flagged);
    }

    bp::list jacobians() const
    {
      bp::list out;
      for (const auto & J : ws_.J)
        out.append(Eigen::MatrixXd(J));
      return out;
    }

    bp::tuple solveBatch(
      const coop_pin::RowMatrixXd & Q, const coop_pin::RowMatrixXd & V, const coop_pin::RowMatrixXd & T,
      double alpha, double beta, bool baumgarte, const coop_pin::RowMatrixXd & W, int threads) const
    {
      coop_pin::GaussBatch out;
      {
        NoGil release;
        coop_pin::gaussDynamicsBatch(model_, chain_, options(alpha, beta, baumgarte, Eigen::VectorXd()), Q, V, T,
                                     W, threads, out);
      }
      return bp::make_tuple(out.ddq, out.a_o, out.h, out.h_o, Eigen::VectorXi(out.status));
    }

  private:
    pinocchio::Model model_;
    pinocchio::Data data_;
    Eigen::VectorXd q_, v_, tau_; // inputs of solveArms
    coop_pin::ChainConstants chain_;
    coop_pin::GaussWorkspace ws_;
    coop_pin::GaussResult res_;
    coop_pin::StepWorkspace step_ws_;
    coop_pin::StepResult step_;
  };
} // namespace

// ---------------------------------------------------------------------------------------------
// ArmKernel: the per-period model terms of one arm's controller (coop_pin/arm_terms.hpp).
namespace
{
  using VecRef = Eigen::Ref<const Eigen::VectorXd>;

  class ArmKernel
  {
  public:
    ArmKernel(const pinocchio::Model & model, int ee_frame)
    : model_(model)
    , data_(model_)
    , ee_(static_cast<pinocchio::FrameIndex>(ee_frame))
    , out_(model_)
    {
    }

    /// -> (wMee, J, Jdot v, Lambda, Gamma) at (q, v).
    bp::tuple terms(const VecRef & q, const VecRef & v)
    {
      {
        NoGil release;
        coop_pin::armDynamicsTerms(model_, data_, ee_, q, v, out_);
      }
      return bp::make_tuple(out_.wMee, Eigen::MatrixXd(out_.J), Eigen::VectorXd(out_.acc), out_.M, out_.nle);
    }

  private:
    pinocchio::Model model_;
    pinocchio::Data data_;
    pinocchio::FrameIndex ee_;
    coop_pin::ArmTerms out_;
  };

  void exposeArmKernel()
  {
    bp::class_<ArmKernel, boost::noncopyable>(
      "ArmKernel",
      "Per-period model terms of one arm's controller; owns a copy of the arm's model, its Data and scratch.",
      bp::init<const pinocchio::Model &, int>(bp::args("self", "model", "ee_frame"),
                                              "model: the arm's world-rooted model; ee_frame: its EE frame index."))
      .def("terms", &ArmKernel::terms, bp::args("self", "q", "v"),
           "-> (wMee, J (6, nv), Jdot v (6,), Lambda (nv, nv) symmetric, Gamma (nv,)) at (q, v).");
  }
} // namespace

// ---------------------------------------------------------------------------------------------
// PositionImpedanceKernel: one period of position-based impedance (coop_pin/position_impedance.hpp).
namespace
{
  class PositionImpedanceKernel
  {
  public:
    PositionImpedanceKernel(
      const pinocchio::Model & arm, int ee_frame, const pinocchio::Model & model, bool same_model,
      const Eigen::MatrixXd & M_inv, const Eigen::MatrixXd & D, const Eigen::VectorXd & scalars, int feedforward,
      bool dynamic_inverse, bool wrench_feedforward)
    : arm_(arm)
    , arm_data_(arm_)
    , model_(model)
    , model_data_(model_)
    , ee_(static_cast<pinocchio::FrameIndex>(ee_frame))
    , same_model_(same_model)
    , ws_(arm_, model_)
    {
      s_.M_inv = M_inv;
      s_.D = D;
      if (scalars.size() != 7)
        throw std::invalid_argument("scalars: (k, kappa, kp, kd, null_k, null_d, dt) expected");
      s_.k = scalars[0];
      s_.kappa = scalars[1];
      s_.kp = scalars[2];
      s_.kd = scalars[3];
      s_.null_k = scalars[4];
      s_.null_d = scalars[5];
      s_.dt = scalars[6];
      s_.feedforward = feedforward;
      s_.dynamic_inverse = dynamic_inverse;
      s_.wrench_feedforward = wrench_feedforward;
    }

    /// -> (tau, a_cmd, q_cmd after the period, v_cmd after the period).
    bp::tuple period(
      const VecRef & q, const VecRef & v, const VecRef & h, const pinocchio::SE3 & wMdes, const VecRef & twist_d,
      const VecRef & acc_d, const VecRef & h_d, const VecRef & q_cmd, const VecRef & v_cmd, const VecRef & rest)
    {
      const Eigen::Index nv = arm_.nv;
      for (const VecRef * x : {&q, &v, &q_cmd, &v_cmd, &rest})
        if (x->size() != nv)
          throw std::invalid_argument("PositionImpedanceKernel.period: joint vectors of size nv = " + std::to_string(nv)
                                      + " expected, got " + std::to_string(x->size()));
      for (const VecRef * x : {&h, &twist_d, &acc_d, &h_d})
        if (x->size() != 6)
          throw std::invalid_argument("PositionImpedanceKernel.period: wrench, twist and acceleration of size 6 "
                                      "expected, got " + std::to_string(x->size()));
      {
        NoGil release;
        const coop_pin::PositionImpedanceInput in{q, v, h, wMdes, twist_d, acc_d, h_d, q_cmd, v_cmd, rest};
        coop_pin::positionImpedancePeriod(arm_, arm_data_, ee_, model_, model_data_, same_model_, s_, in, ws_, out_);
      }
      return bp::make_tuple(out_.tau, out_.a_cmd, out_.q_cmd, out_.v_cmd);
    }

  private:
    pinocchio::Model arm_;
    pinocchio::Data arm_data_;
    pinocchio::Model model_;
    pinocchio::Data model_data_;
    pinocchio::FrameIndex ee_;
    bool same_model_;
    coop_pin::PositionImpedanceSettings s_;
    coop_pin::PositionImpedanceWorkspace ws_;
    coop_pin::PositionImpedanceOutput out_;
  };

  void exposePositionImpedanceKernel()
  {
    bp::class_<PositionImpedanceKernel, boost::noncopyable>(
      "PositionImpedanceKernel",
      "One period of position-based impedance (PositionBasedImpedance.__call__); owns copies of the arm's and "
      "the dynamic model, their Data and scratch.",
      bp::init<const pinocchio::Model &, int, const pinocchio::Model &, bool, const Eigen::MatrixXd &,
               const Eigen::MatrixXd &, const Eigen::VectorXd &, int, bool, bool>(
        bp::args("self", "arm", "ee_frame", "model", "same_model", "M_inv", "D", "scalars", "feedforward",
                 "dynamic_inverse", "wrench_feedforward"),
        "scalars: (k, kappa, kp, kd, null_k, null_d, dt); feedforward: 0 motion, 1 full, 2 none."))
      .def("period", &PositionImpedanceKernel::period,
           bp::args("self", "q", "v", "h", "wMdes", "twist_d", "acc_d", "h_d", "q_cmd", "v_cmd", "rest"),
           "-> (tau, a_cmd, q_cmd, v_cmd after the period).");
  }
} // namespace

// ---------------------------------------------------------------------------------------------
// CoordinatorKernel: the coordinator's per-period setpoints (coop_pin/coordinator.hpp).
namespace
{
  class CoordinatorKernel
  {
  public:
    CoordinatorKernel(
      double mass, const Eigen::MatrixXd & inertia, const Eigen::VectorXd & gravity, const Eigen::MatrixXd & o_r,
      const Eigen::MatrixXd & o_R, const Eigen::MatrixXd & offsets, const Eigen::MatrixXd & pinv_o,
      const Eigen::MatrixXd & h_int_o)
    {
      const Eigen::Index N = o_r.rows();
      if (o_r.cols() != 3 || o_R.rows() != 3 * N || o_R.cols() != 3 || offsets.rows() != N || offsets.cols() != 3
          || pinv_o.rows() != 6 * N || pinv_o.cols() != 6 || (h_int_o.rows() != 0 && h_int_o.rows() != N)
          || inertia.rows() != 3 || inertia.cols() != 3 || gravity.size() != 3)
        throw std::invalid_argument("CoordinatorKernel: inconsistent shapes");
      c_.mass = mass;
      c_.inertia = inertia;
      c_.gravity = gravity;
      c_.o_r = o_r;
      for (Eigen::Index i = 0; i < N; ++i)
        c_.o_R.push_back(o_R.block<3, 3>(3 * i, 0));
      c_.offsets = offsets;
      c_.pinv_o = pinv_o;
      c_.h_int_o = h_int_o;
    }

    /// -> (list of N wMee_i^d, twists (N, 6), accelerations (N, 6), wrenches (N, 6)).
    bp::tuple setpoints(const pinocchio::SE3 & wMo, const VecRef & twist_o, const VecRef & acc_o)
    {
      if (twist_o.size() != 6 || acc_o.size() != 6)
        throw std::invalid_argument("CoordinatorKernel.setpoints: twist and acceleration of size 6 expected");
      {
        NoGil release;
        coop_pin::coordinatorSetpoints(c_, wMo, twist_o, acc_o, out_);
      }
      bp::list poses;
      for (const auto & M : out_.poses)
        poses.append(M);
      const Eigen::MatrixXd twist = out_.twist, acc = out_.acc, wrench = out_.wrench;
      return bp::make_tuple(poses, twist, acc, wrench);
    }

  private:
    coop_pin::CoordinatorConstants c_;
    coop_pin::CoordinatorSetpoints out_;
  };

  void exposeCoordinatorKernel()
  {
    bp::class_<CoordinatorKernel, boost::noncopyable>(
      "CoordinatorKernel", "The coordinator's per-period setpoints (ObjectCoordinator.__call__ outside a blend).",
      bp::init<double, const Eigen::MatrixXd &, const Eigen::VectorXd &, const Eigen::MatrixXd &,
               const Eigen::MatrixXd &, const Eigen::MatrixXd &, const Eigen::MatrixXd &, const Eigen::MatrixXd &>(
        bp::args("self", "mass", "inertia", "gravity", "o_r", "o_R", "offsets", "pinv_o", "h_int_o"),
        "o_r, offsets (N, 3); o_R (3N, 3) stacked; pinv_o (6N, 6); h_int_o (N, 6) or (0, 6)."))
      .def("setpoints", &CoordinatorKernel::setpoints, bp::args("self", "wMo", "twist_o", "acc_o"),
           "-> (list of N SE3 wMee_i^d, twists (N, 6), accelerations (N, 6), wrenches h_i^d (N, 6)).");
  }
} // namespace

BOOST_PYTHON_MODULE(_core)
{
  bp::import("pinocchio"); // registers the converters of pinocchio.Model
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<coop_pin::RowMatrixXd>();
  eigenpy::enableEigenPySpecific<Eigen::VectorXi>();
  bp::scope().attr("pinocchio_version") = PINOCCHIO_VERSION;

  bp::class_<StepSettings>("StepSettings", "Options of a Simulator's steps (make them with step_settings).",
                           bp::no_init);
  bp::def("step_settings", &stepSettings,
          bp::args("rk4", "project", "project_tol", "max_iter", "mu0", "mu_scale", "alpha", "beta", "baumgarte"),
          "StepSettings: RK4 (else semi-implicit Euler), projection and its IK tolerance, steps and damping, "
          "Baumgarte gains.");
  bp::class_<GaussKernel, boost::noncopyable>(
    "GaussKernel",
    "Structured Gauss solve (2.46)-(2.47) of one closed chain; owns a copy of the model, its Data and scratch.",
    bp::init<const pinocchio::Model &, const bp::list &, int, const bp::list &, const Eigen::MatrixXd &, double,
             const Eigen::MatrixXd &, const Eigen::VectorXd &, const Eigen::VectorXd &>(
      bp::args("self", "model", "ee_frames", "object_frame", "nv", "grasps", "mass", "inertia", "gravity",
               "singular_tol"),
      "grasps: (4N, 4) stacked homogeneous oMee_i; inertia (3, 3) at the COM, object axes."))
    .def("solve", &GaussKernel::solve,
         bp::args("self", "q", "v", "tau", "alpha", "beta", "baumgarte", "object_wrench"),
         "-> (ddq, a_o, h (N, 6), h_o, a (N, 6), K, status, flagged arms); object_wrench of size 0 for none.")
    .def("solve_arms", &GaussKernel::solveArms,
         bp::args("self", "q", "v", "tau", "alpha", "beta", "baumgarte", "object_wrench"),
         "solve() on lists of N float64 (nv_i,) arrays; None if the inputs are anything else or not finite.")
    .def("step", &GaussKernel::step, bp::args("self", "q", "v", "tau", "dt", "settings", "object_wrench"),
         "One Simulator step -> (q_next, v_next, solve() tuple at the start state, status); status != 0: redo "
         "the step in Python.")
    .def("step_arms", &GaussKernel::stepArms, bp::args("self", "q", "v", "tau", "dt", "settings", "object_wrench"),
         "step() on lists of N float64 (nv_i,) arrays; None if the inputs are anything else or not finite.")
    .def("jacobians", &GaussKernel::jacobians, bp::arg("self"),
         "EE Jacobians J_i (6, nv_i), world axes, of the last solve.")
    .def("solve_batch", &GaussKernel::solveBatch,
         bp::args("self", "Q", "V", "T", "alpha", "beta", "baumgarte", "W", "threads"),
         "Rows of Q, V, T (B, sum nv) -> (ddq (B, sum nv), a_o (B, 6), h (B, 6N), h_o (B, 6), status (B,)); "
         "W (B, 6) object wrenches or (0, 6) for none.");
  exposeArmKernel();
  exposePositionImpedanceKernel();
  exposeCoordinatorKernel();
}
