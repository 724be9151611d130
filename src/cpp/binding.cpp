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
#include "coop_pin/lemma3.hpp"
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

  /// Copies a list (or tuple) of N aligned, C-contiguous one-dimensional float64 numpy arrays of
  /// lengths nv_i into x; false for anything else or a non-finite entry (the caller then runs the
  /// Python checks and conversions).
  bool readArms(PyObject * seq, const std::vector<Eigen::Index> & nv, Eigen::VectorXd & x)
  {
    if (!(PyList_Check(seq) || PyTuple_Check(seq)) || PySequence_Fast_GET_SIZE(seq) != Py_ssize_t(nv.size()))
      return false;
    Eigen::Index o = 0;
    for (std::size_t i = 0; i < nv.size(); ++i)
    {
      PyObject * item = PySequence_Fast_GET_ITEM(seq, i);
      if (!eigenpy::call_PyArray_Check(item))
        return false;
      PyArrayObject * a = reinterpret_cast<PyArrayObject *>(item);
      if (PyArray_NDIM(a) != 1 || PyArray_DIM(a, 0) != nv[i] || PyArray_TYPE(a) != NPY_DOUBLE
          || !PyArray_ISCARRAY_RO(a) || PyArray_ISBYTESWAPPED(a))
        return false;
      std::memcpy(x.data() + o, PyArray_DATA(a), sizeof(double) * std::size_t(nv[i]));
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
    using CRef = Eigen::Ref<const Eigen::VectorXd>;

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

    /// -> (ddq per arm, a_o, h (N, 6), h_o, a (N, 6), K, status, flagged arms), fresh arrays.
    bp::tuple solve(
      const CRef & q, const CRef & v, const CRef & tau, double alpha, double beta, bool baumgarte,
      const bp::object & wrench)
    {
      const coop_pin::GaussOptions opt = options(alpha, beta, baumgarte, objectWrench(wrench));
      {
        NoGil release;
        coop_pin::gaussDynamics(model_, data_, chain_, opt, q, v, tau, ws_, res_);
      }
      return result(res_);
    }

    /// solve() on per-arm lists of float64 arrays, read without conversion; None if they are not
    /// exactly that (then the caller checks and stacks them in Python).
    bp::object solveArms(
      const bp::object & q, const bp::object & v, const bp::object & tau, double alpha, double beta,
      bool baumgarte, const bp::object & wrench)
    {
      if (!(readArms(q.ptr(), chain_.nv, q_) && readArms(v.ptr(), chain_.nv, v_)
            && readArms(tau.ptr(), chain_.nv, tau_)))
        return bp::object();
      return solve(q_, v_, tau_, alpha, beta, baumgarte, wrench);
    }

    /// One Simulator step (step.hpp) -> (q_next per arm, v_next per arm, solve() tuple of the first
    /// stage, status).
    bp::tuple step(
      const CRef & q, const CRef & v, const CRef & tau, double dt, const StepSettings & settings,
      const bp::object & wrench)
    {
      coop_pin::GaussOptions gauss = settings.gauss;
      const Eigen::VectorXd w = objectWrench(wrench);
      gauss.has_object_wrench = w.size() == 6;
      if (gauss.has_object_wrench)
        gauss.object_wrench = w;
      {
        NoGil release;
        coop_pin::simulatorStep(model_, data_, chain_, gauss, settings.step, q, v, tau, dt, step_ws_, step_);
      }
      ArrayPack pack(2 * model_.nv + resultSize());
      bp::list q_next = pack.perArm(chain_, step_.q), v_next = pack.perArm(chain_, step_.v);
      return bp::make_tuple(q_next, v_next, result(step_.first, pack), step_.status);
    }

    /// step() on per-arm lists of float64 arrays, read without conversion; None if they are not exactly that.
    bp::object stepArms(
      const bp::object & q, const bp::object & v, const bp::object & tau, double dt, const StepSettings & settings,
      const bp::object & wrench)
    {
      if (!(readArms(q.ptr(), chain_.nv, q_) && readArms(v.ptr(), chain_.nv, v_)
            && readArms(tau.ptr(), chain_.nv, tau_)))
        return bp::object();
      return step(q_, v_, tau_, dt, settings, wrench);
    }

    /// The object wrench argument: None (none) or a float64 (6,) array (checked by the caller).
    static Eigen::VectorXd objectWrench(const bp::object & wrench)
    {
      if (wrench.is_none())
        return Eigen::VectorXd();
      return bp::extract<Eigen::VectorXd>(wrench)();
    }

    /// Fresh float64 arrays of one call, made as C-contiguous writable views of one new buffer
    /// (one allocation per call instead of one per array; each view keeps the buffer alive).
    class ArrayPack
    {
    public:
      explicit ArrayPack(npy_intp size) : size_(size)
      {
        PyObject * a = eigenpy::call_PyArray_SimpleNew(1, &size, NPY_DOUBLE);
        if (a == nullptr)
          bp::throw_error_already_set();
        base_ = bp::object(bp::handle<>(a));
        data_ = static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(a)));
      }

      /// The next slice as an array of shape (rows,) (cols == 0) or (rows, cols) holding src (row-major).
      bp::object add(npy_intp rows, npy_intp cols, const double * src)
      {
        const npy_intp n = rows * (cols ? cols : 1);
        if (used_ + n > size_)
          throw std::logic_error("coop_pin: ArrayPack too small");
        double * dst = data_ + used_;
        std::memcpy(dst, src, sizeof(double) * std::size_t(n));
        used_ += n;
        npy_intp shape[2] = {rows, cols};
        PyObject * view =
          eigenpy::call_PyArray_New(&PyArray_Type, cols ? 2 : 1, shape, NPY_DOUBLE, dst, NPY_ARRAY_CARRAY);
        if (view == nullptr)
          bp::throw_error_already_set();
        Py_INCREF(base_.ptr()); // PyArray_SetBaseObject steals a reference
        if (PyArray_SetBaseObject(reinterpret_cast<PyArrayObject *>(view), base_.ptr()) < 0)
        {
          Py_DECREF(view);
          bp::throw_error_already_set();
        }
        return bp::object(bp::handle<>(view));
      }

      /// Arm i's segment of a stacked vector x as its own array, for every arm.
      bp::list perArm(const coop_pin::ChainConstants & chain, const Eigen::VectorXd & x)
      {
        bp::list out;
        for (std::size_t i = 0; i < chain.arms(); ++i)
          out.append(add(chain.nv[i], 0, x.data() + chain.offset[i]));
        return out;
      }

    private:
      bp::object base_;
      double * data_ = nullptr;
      npy_intp size_, used_ = 0;
    };

    /// Doubles of one result(): ddq, a_o, h, h_o, a, K.
    npy_intp resultSize() const { return model_.nv + 6 + 6 * npy_intp(chain_.arms()) * 2 + 6 + 36; }

    bp::tuple result(const coop_pin::GaussResult & r) const
    {
      ArrayPack pack(resultSize());
      return result(r, pack);
    }

    bp::tuple result(const coop_pin::GaussResult & r, ArrayPack & pack) const
    {
      bp::list flagged;
      for (int i : r.flagged)
        flagged.append(i);
      const npy_intp N = static_cast<npy_intp>(chain_.arms());
      const coop_pin::Matrix6 K = r.K.transpose(); // row-major order
      // h and a are 6 x N column-major: their memory is the (N, 6) row-major array
      bp::list ddq = pack.perArm(chain_, r.ddq);
      bp::object a_o = pack.add(6, 0, r.a_o.data()), h = pack.add(N, 6, r.h.data());
      bp::object h_o = pack.add(6, 0, r.h_o.data()), a = pack.add(N, 6, r.a.data()), Kp = pack.add(6, 6, K.data());
      return bp::make_tuple(ddq, a_o, h, h_o, a, Kp, r.status, flagged);
    }

    /// True when chainPasses takes the world-frame revolute recursion (RevolutePasses).
    bool revolutePasses() const { return ws_.passes.active; }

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

  // ---- Lemma 3's per-sample terms (lemma3.hpp) ----

  /// None or a pinocchio.Model -> nullptr or a pointer to the C++ model inside the Python object.
  const pinocchio::Model * optionalModel(const bp::object & model)
  {
    if (model.is_none())
      return nullptr;
    return &static_cast<const pinocchio::Model &>(bp::extract<const pinocchio::Model &>(model));
  }

  /// lemma3Terms -> (LEMMA3_TERMS, B) array, or None if some Lambda is not positive definite.
  bp::object pyLemma3Terms(
    const pinocchio::Model & true_lo, const bp::object & true_hi, const bp::object & estimate, double c,
    const bp::object & gamma, const coop_pin::RowMatrixXd & Q, const coop_pin::RowMatrixXd & V,
    const Eigen::VectorXd & t, int threads)
  {
    const coop_pin::Lemma3Models models{&true_lo, optionalModel(true_hi), optionalModel(estimate), c,
                                        optionalModel(gamma)};
    coop_pin::RowMatrixXd out;
    bool ok;
    {
      NoGil release;
      ok = coop_pin::lemma3Terms(models, Q, V, t, threads, out);
    }
    return ok ? bp::object(out) : bp::object();
  }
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

BOOST_PYTHON_MODULE(_kernels)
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
         "-> (ddq per arm, a_o, h (N, 6), h_o, a (N, 6), K, status, flagged arms); object_wrench None or (6,).")
    .def("solve_arms", &GaussKernel::solveArms,
         bp::args("self", "q", "v", "tau", "alpha", "beta", "baumgarte", "object_wrench"),
         "solve() on lists of N float64 (nv_i,) arrays; None if the inputs are anything else or not finite.")
    .def("step", &GaussKernel::step, bp::args("self", "q", "v", "tau", "dt", "settings", "object_wrench"),
         "One Simulator step -> (q_next per arm, v_next per arm, solve() tuple at the start state, status); "
         "status != 0: redo "
         "the step in Python.")
    .def("step_arms", &GaussKernel::stepArms, bp::args("self", "q", "v", "tau", "dt", "settings", "object_wrench"),
         "step() on lists of N float64 (nv_i,) arrays; None if the inputs are anything else or not finite.")
    .add_property("revolute_passes", &GaussKernel::revolutePasses,
                  "True when every joint is revolute and the passes run in world axes on 3-vectors, "
                  "False on Pinocchio's joint visitor.")
    .def("jacobians", &GaussKernel::jacobians, bp::arg("self"),
         "EE Jacobians J_i (6, nv_i), world axes, of the last solve.")
    .def("solve_batch", &GaussKernel::solveBatch,
         bp::args("self", "Q", "V", "T", "alpha", "beta", "baumgarte", "W", "threads"),
         "Rows of Q, V, T (B, sum nv) -> (ddq (B, sum nv), a_o (B, 6), h (B, 6N), h_o (B, 6), status (B,)); "
         "W (B, 6) object wrenches or (0, 6) for none.");

  bp::scope().attr("LEMMA3_MIN_NV") = coop_pin::LEMMA3_MIN_NV;
  bp::scope().attr("LEMMA3_MAX_NV") = coop_pin::LEMMA3_MAX_NV;
  bp::def("lemma3_terms", &pyLemma3Terms,
          bp::args("true_lo", "true_hi", "estimate", "c", "gamma", "Q", "V", "t", "threads"),
          "Lemma 3's terms at the rows of Q, V (B, nv) -> (11, B), the fields of robust.terms.ModelErrorTerms, or None "
          "if some Lambda is not positive definite. True model: true_lo, interpolated to true_hi (or None) at the "
          "payload fractions t (B,); Lambda_hat from estimate's crba (None: c I), Gamma_hat from gamma's rnea (None: "
          "0). On `threads` threads, each with its own Data.");
  exposeArmKernel();
  exposePositionImpedanceKernel();
  exposeCoordinatorKernel();
}
