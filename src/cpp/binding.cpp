// Thin boost.python binding of the kernels in coop_pin/ (module coop_pin.kernels._kernels).
//
// Functions take the very pinocchio.Model Python holds (pinocchio's own converters, registered
// by `import pinocchio`) and numpy arrays through eigenpy. A GaussKernel owns a copy of the
// model, its Data and its workspace: one kernel per system and thread, nothing shared.
//
// The boundary: every entry point checks the shape of each array it indexes with (and that the
// solvers' inputs are finite) before any work, and throws std::invalid_argument naming the
// argument, which boost.python raises as ValueError (a wrong dtype or rank is eigenpy's
// ArgumentError, a TypeError). Results come back as named records (RecordType: types made once
// at import, whose fields are read by name); status bits and modes are the kernels'
// enums, exposed as _kernels.GaussStatus, _kernels.Lemma3Status, _kernels.FeedForward.
#include <cmath>
#include <cstddef>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <boost/python.hpp>
#include <structmember.h>
#include <eigenpy/eigenpy.hpp>

#include "coop_pin/arm_terms.hpp"
#include "coop_pin/coordinator.hpp"
#include "coop_pin/derivatives.hpp"
#include "coop_pin/gauss.hpp"
#include "coop_pin/lemma3.hpp"
#include "coop_pin/planner_knot.hpp"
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

  // ---- argument checks: std::invalid_argument (ValueError) naming the argument ----

  /// "(rows,)" for cols < 0, else "(rows, cols)"; a negative rows is written "B" (any).
  std::string shape(Eigen::Index rows, Eigen::Index cols = -1)
  {
    const std::string r = rows < 0 ? std::string("B") : std::to_string(rows);
    return "(" + r + (cols < 0 ? std::string(",)") : ", " + std::to_string(cols) + ")");
  }

  [[noreturn]] void badArgument(const char * where, const char * arg, const std::string & what)
  {
    throw std::invalid_argument(std::string(where) + ": " + arg + " " + what);
  }

  /// A vector argument of size n.
  template<typename Vec>
  void requireSize(const char * where, const char * arg, const Vec & x, Eigen::Index n)
  {
    if (x.size() != n)
      badArgument(where, arg, "has shape " + shape(x.size()) + ", expected " + shape(n));
  }

  /// A matrix argument of shape (rows, cols); rows < 0: any number of rows.
  template<typename Mat>
  void requireShape(const char * where, const char * arg, const Mat & x, Eigen::Index rows, Eigen::Index cols)
  {
    if ((rows >= 0 && x.rows() != rows) || x.cols() != cols)
      badArgument(where, arg, "has shape " + shape(x.rows(), x.cols()) + ", expected " + shape(rows, cols));
  }

  /// An argument with only finite entries (what the kernels solve with; NaN would be garbage out).
  /// x * 0 is NaN exactly at an infinite or NaN entry, so one branch-free sum tells (a third of
  /// allFinite's instructions on the 14 entries of a dual-arm state).
  template<typename Mat>
  void requireFinite(const char * where, const char * arg, const Mat & x)
  {
    if (std::isnan((x.array() * 0.).sum()))
      badArgument(where, arg, "has non-finite entries, finite values expected");
  }

  /// `m` as a numpy array of shape (rows, cols) whatever its sizes (eigenpy's conversion makes a
  /// matrix of one row or one column a 1-D array: a batch of one state would lose its axis).
  bp::object array2d(const coop_pin::RowMatrixXd & m)
  {
    npy_intp shape[2] = {npy_intp(m.rows()), npy_intp(m.cols())};
    PyObject * a = eigenpy::call_PyArray_SimpleNew(2, shape, NPY_DOUBLE);
    if (a == nullptr)
      bp::throw_error_already_set();
    if (m.size() > 0)
      std::memcpy(PyArray_DATA(reinterpret_cast<PyArrayObject *>(a)), m.data(), sizeof(double) * std::size_t(m.size()));
    return bp::object(bp::handle<>(a));
  }

  /// A frame index of model.
  void requireFrame(const char * where, const char * arg, const pinocchio::Model & model, long frame)
  {
    if (frame < 0 || frame >= long(model.nframes))
      badArgument(where, arg, "is " + std::to_string(frame) + ", expected a frame index in [0, "
                                + std::to_string(model.nframes) + ")");
  }

  // ---- named records ----

  /// One field of a record type: its name and docstring.
  struct RecordField
  {
    const char * name;
    const char * doc;
  };

  /// A record instance: the object head and one reference per field.
  struct RecordObject
  {
    PyObject_HEAD
    PyObject * items[1]; // tp_basicsize holds one per field
  };

  /// A named record type, made once at import and exposed in the module: a heap type whose
  /// instances hold one object per field, read-only, read by name (T_OBJECT_EX member
  /// descriptors, which CPython's LOAD_ATTR specializes to a slot read) or by position (len,
  /// indexing, unpacking). Made as cheaply as a tuple of its fields; unlike a PyStructSequence,
  /// whose fields CPython 3.11 reads through its generic attribute lookup (~200 instructions a
  /// field on the single-state solve's hot path).
  class RecordType
  {
  public:
    /// qualified: "coop_pin.kernels._kernels.Name"; fields: ending with {nullptr, nullptr}.
    /// All static: the type keeps pointers to them.
    void expose(const char * qualified, const char * doc, const RecordField * fields)
    {
      size_ = 0;
      while (fields[size_].name)
        ++size_;
      members_.clear();
      for (std::size_t i = 0; i < size_; ++i)
      {
        const auto offset = Py_ssize_t(offsetof(RecordObject, items) + i * sizeof(PyObject *));
        members_.push_back({fields[i].name, T_OBJECT_EX, offset, READONLY, fields[i].doc});
      }
      members_.push_back({nullptr, 0, 0, 0, nullptr});
      slots_ = {{Py_tp_doc, const_cast<char *>(doc)},
                {Py_tp_members, members_.data()},
                {Py_tp_dealloc, reinterpret_cast<void *>(&dealloc)},
                {Py_tp_traverse, reinterpret_cast<void *>(&traverse)},
                {Py_tp_clear, reinterpret_cast<void *>(&clear)},
                {Py_sq_length, reinterpret_cast<void *>(&length)},
                {Py_sq_item, reinterpret_cast<void *>(&item)},
                {0, nullptr}};
      spec_ = {qualified, int(offsetof(RecordObject, items) + size_ * sizeof(PyObject *)), 0,
               Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC, slots_.data()};
      type_ = reinterpret_cast<PyTypeObject *>(PyType_FromSpec(&spec_));
      if (type_ == nullptr)
        bp::throw_error_already_set();
      const char * name = std::strrchr(qualified, '.') + 1;
      bp::scope().attr(name) = bp::object(bp::handle<>(bp::borrowed(reinterpret_cast<PyObject *>(type_))));
    }

    /// A new record of `values`, in the order of the fields.
    bp::object operator()(std::initializer_list<bp::object> values) const
    {
      if (values.size() != size_)
        throw std::logic_error("coop_pin: a record got another number of values than it has fields");
      PyObject * r = type_->tp_alloc(type_, 0); // zeroed, GC-tracked, holds a reference to the type
      if (r == nullptr)
        bp::throw_error_already_set();
      PyObject ** items = reinterpret_cast<RecordObject *>(r)->items;
      for (const bp::object & v : values)
        *items++ = bp::incref(v.ptr());
      return bp::object(bp::handle<>(r));
    }

  private:
    static Py_ssize_t length(PyObject * self)
    {
      return (Py_TYPE(self)->tp_basicsize - Py_ssize_t(offsetof(RecordObject, items))) / Py_ssize_t(sizeof(PyObject *));
    }

    static PyObject * item(PyObject * self, Py_ssize_t i)
    {
      if (i < 0 || i >= length(self))
      {
        PyErr_SetString(PyExc_IndexError, "record index out of range");
        return nullptr;
      }
      PyObject * x = reinterpret_cast<RecordObject *>(self)->items[i];
      Py_INCREF(x);
      return x;
    }

    static int traverse(PyObject * self, visitproc visit, void * arg)
    {
      Py_VISIT(Py_TYPE(self));
      for (Py_ssize_t i = 0; i < length(self); ++i)
        Py_VISIT(reinterpret_cast<RecordObject *>(self)->items[i]);
      return 0;
    }

    static int clear(PyObject * self)
    {
      for (Py_ssize_t i = 0; i < length(self); ++i)
        Py_CLEAR(reinterpret_cast<RecordObject *>(self)->items[i]);
      return 0;
    }

    static void dealloc(PyObject * self)
    {
      PyTypeObject * type = Py_TYPE(self);
      PyObject_GC_UnTrack(self);
      clear(self);
      type->tp_free(self);
      Py_DECREF(type);
    }

    PyTypeObject * type_ = nullptr;
    std::size_t size_ = 0;
    std::vector<PyMemberDef> members_;
    std::vector<PyType_Slot> slots_;
    PyType_Spec spec_{};
  };

  RecordField GAUSS_SOLUTION_FIELDS[] = {
    {"ddq", "joint accelerations per arm: list of N (nv_i,) arrays, rad/s^2"},
    {"a_o", "object acceleration (6,), world axes, classical"},
    {"h", "wrenches h_i on EE i (N, 6)"},
    {"h_o", "the arms' wrench on the object h_o (6,) of (2.27)"},
    {"a", "EE accelerations (N, 6), classical"},
    {"K", "object-level matrix M_o + sum G_i M_i G_i^T (6, 6)"},
    {"status", "GaussStatus bits (int); with KERNEL_FAILED the arrays are None"},
    {"flagged", "arms that need the exact regularity test (list of int)"},
    {nullptr, nullptr}};
  RecordField STEP_SOLUTION_FIELDS[] = {
    {"q", "joint positions after the step per arm: list of N (nv_i,) arrays; None with a nonzero status"},
    {"v", "joint velocities after the step per arm; None with a nonzero status"},
    {"first", "GaussSolution of the first stage (at the start state); None with a nonzero status"},
    {"status", "GaussStatus bits of any stage or of the projection (int): nonzero, redo the step in Python"},
    {nullptr, nullptr}};
  RecordField DERIVATIVES_SOLUTION_FIELDS[] = {
    {"ddq", "joint accelerations (sum nv,), arms stacked, rad/s^2"},
    {"a_o", "object acceleration (6,), world axes, classical"},
    {"h", "wrenches h_i on EE i (N, 6)"},
    {"ddq_dq", "partials of ddq w.r.t. the stacked q (nv, nv)"},
    {"ddq_dv", "... w.r.t. v (nv, nv)"},
    {"ddq_dtau", "... w.r.t. tau (nv, nv)"},
    {"dh_dq", "partials of h.ravel() w.r.t. q (6N, nv)"},
    {"dh_dv", "... w.r.t. v (6N, nv)"},
    {"dh_dtau", "... w.r.t. tau (6N, nv)"},
    {"da_o_dq", "partials of a_o w.r.t. q (6, nv)"},
    {"da_o_dv", "... w.r.t. v (6, nv)"},
    {"da_o_dtau", "... w.r.t. tau (6, nv)"},
    {"status", "GaussStatus bits (int); with OBJECT_NOT_SPD or KERNEL_FAILED the arrays are None"},
    {"flagged", "arms that need the exact regularity test (list of int)"},
    {nullptr, nullptr}};
  RecordField DERIVATIVES_BATCH_FIELDS[] = {
    {"ddq", "joint accelerations (B, sum nv)"},
    {"a_o", "object accelerations (B, 6)"},
    {"h", "EE wrenches (B, 6N), arm i in columns 6i..6i+5"},
    {"ddq_dx", "partials of ddq (B, nv * 3 nv): row k is state k's (nv, 3 nv) matrix, row-major"},
    {"h_dx", "partials of h (B, 6N * 3 nv)"},
    {"a_o_dx", "partials of a_o (B, 6 * 3 nv)"},
    {"status", "GaussStatus bits per row (B,); rows with a nonzero status are zero"},
    {nullptr, nullptr}};
  RecordField BATCH_SOLUTION_FIELDS[] = {
    {"ddq", "joint accelerations (B, sum nv)"},
    {"a_o", "object accelerations (B, 6)"},
    {"h", "EE wrenches (B, 6N), arm i in columns 6i..6i+5"},
    {"h_o", "the arms' wrench on the object (B, 6)"},
    {"status", "GaussStatus bits per row (B,); rows with OBJECT_NOT_SPD or KERNEL_FAILED are zero"},
    {nullptr, nullptr}};
  RecordField LEMMA3_SOLUTION_FIELDS[] = {
    {"terms", "(len(LEMMA3_TERMS), B): row j is the term named LEMMA3_TERMS[j] of every sample"},
    {"status", "Lemma3Status bits per sample (B,); a failed sample's terms are NaN"},
    {nullptr, nullptr}};
  RecordField ARM_TERMS_FIELDS[] = {
    {"wMee", "EE placement in the world (pinocchio.SE3)"},
    {"J", "EE Jacobian (6, nv), world axes at the EE origin"},
    {"Jdot_v", "EE classical acceleration at a = 0 (6,)"},
    {"Lambda", "joint-space inertia (nv, nv), symmetric"},
    {"Gamma", "Coriolis, centrifugal and gravity torques (nv,)"},
    {nullptr, nullptr}};
  RecordField IMPEDANCE_PERIOD_FIELDS[] = {
    {"tau", "joint torques (nv,), N m"},
    {"a_cmd", "commanded joint acceleration (nv,)"},
    {"q_cmd", "commanded joint positions after the period (nv,)"},
    {"v_cmd", "commanded joint velocities after the period (nv,)"},
    {nullptr, nullptr}};
  RecordField COORDINATOR_SETPOINTS_FIELDS[] = {
    {"poses", "list of N desired EE placements wMee_i^d (pinocchio.SE3)"},
    {"twists", "desired EE twists (N, 6)"},
    {"accelerations", "desired EE classical accelerations (N, 6)"},
    {"wrenches", "desired EE wrenches h_i^d (N, 6)"},
    {nullptr, nullptr}};

  RecordType GaussSolution, StepSolution, DerivativesSolution, DerivativesBatchSolution, BatchSolution, Lemma3Solution, ArmTermsRecord, ImpedancePeriod,
    CoordinatorSetpointsRecord;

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

  /// The chain's constants, each argument checked against the model and N = len(ee_frames).
  coop_pin::ChainConstants chainConstants(
    const pinocchio::Model & model, const bp::list & ee_frames, int object_frame, const bp::list & nv,
    const Eigen::MatrixXd & grasps, double mass, const Eigen::MatrixXd & inertia, const Eigen::VectorXd & gravity,
    const Eigen::VectorXd & tol)
  {
    const char * where = "GaussKernel";
    const Eigen::Index N = bp::len(ee_frames);
    if (N < 1)
      badArgument(where, "ee_frames", "is empty, expected one EE frame per arm");
    if (bp::len(nv) != N)
      badArgument(where, "nv", "has " + std::to_string(bp::len(nv)) + " entries, expected len(ee_frames) = "
                                 + std::to_string(N));
    requireShape(where, "grasps", grasps, 4 * N, 4);
    requireShape(where, "inertia", inertia, 3, 3);
    requireSize(where, "gravity", gravity, 3);
    requireSize(where, "singular_tol", tol, N);
    requireFrame(where, "object_frame", model, object_frame);
    coop_pin::ChainConstants c;
    Eigen::Index offset = 0;
    for (Eigen::Index i = 0; i < N; ++i)
    {
      const long frame = bp::extract<long>(ee_frames[i]), n = bp::extract<long>(nv[i]);
      requireFrame(where, "ee_frames[i]", model, frame);
      if (n < 1)
        badArgument(where, "nv[i]", "is " + std::to_string(n) + ", expected >= 1");
      c.ee_frames.push_back(static_cast<pinocchio::FrameIndex>(frame));
      c.nv.push_back(n);
      c.offset.push_back(offset);
      offset += n;
      const Eigen::Matrix4d H = grasps.block<4, 4>(4 * i, 0);
      c.grasps.emplace_back(H.topLeftCorner<3, 3>(), H.topRightCorner<3, 1>());
      c.singular_tol2.push_back(tol[i] * tol[i]);
    }
    if (offset != model.nv)
      badArgument(where, "nv",
                  "sums to " + std::to_string(offset) + ", expected model.nv = " + std::to_string(model.nv));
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


  // ---- the planner's knot (planner_knot.hpp) ----

  /// The cost terms of one action model, checked against a chain of nv joints and N arms once,
  /// when made (GaussKernel.knot_costs); GaussKernel.knot only compares nv and N.
  struct KnotCostsHandle
  {
    coop_pin::KnotCosts costs;
    Eigen::Index nv = 0, arms = 0;
  };

  /// Crocoddyl's arrays of one knot's data (KnotOutput's pointers into their memory), checked
  /// once when made (GaussKernel.knot_buffers). Valid while the arrays' memory lives: the
  /// action data that owns the arrays holds this object.
  struct KnotBuffers
  {
    coop_pin::KnotOutput out;
    Eigen::Index nv = 0;
  };

  /// The data pointer of `array`: a writable, aligned, native float64 numpy array of shape
  /// (rows,) (cols < 0) or (rows, cols) in Eigen's column-major layout (Crocoddyl's arrays).
  double * columnMajorArray(const char * arg, const bp::object & array, npy_intp rows, npy_intp cols)
  {
    const char * where = "GaussKernel.knot_buffers";
    if (!eigenpy::call_PyArray_Check(array.ptr()))
      badArgument(where, arg, "is not a numpy array, expected float64 " + shape(rows, cols));
    PyArrayObject * a = reinterpret_cast<PyArrayObject *>(array.ptr());
    const int ndim = cols < 0 ? 1 : 2;
    const bool sized = PyArray_NDIM(a) == ndim && PyArray_DIM(a, 0) == rows && (cols < 0 || PyArray_DIM(a, 1) == cols);
    if (!sized || PyArray_TYPE(a) != NPY_DOUBLE || PyArray_ISBYTESWAPPED(a) || !PyArray_ISWRITEABLE(a)
        || !PyArray_ISALIGNED(a) || !PyArray_IS_F_CONTIGUOUS(a))
      badArgument(where, arg, "is not a writable, Fortran-ordered float64 array of shape " + shape(rows, cols));
    return static_cast<double *>(PyArray_DATA(a));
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
    , chain_(chainConstants(model_, ee_frames, object_frame, nv, grasps, mass, inertia, gravity, tol))
    , ws_(model_, chain_)
    , step_ws_(model_, chain_)
    , dws_(model_, chain_)
    , kws_(model_, chain_)
    {
    }

    /// -> DerivativesSolution: the Gauss solve and its exact partials (derivatives.hpp); a solve
    /// that throws gives status KERNEL_FAILED (and last_error), no arrays.
    bp::object derivatives(
      const CRef & q, const CRef & v, const CRef & tau, double alpha, double beta, bool baumgarte,
      const bp::object & wrench)
    {
      checkState("GaussKernel.derivatives", q, v, tau);
      return derivativesChecked(q, v, tau,
                                options(alpha, beta, baumgarte, objectWrench("GaussKernel.derivatives", wrench)));
    }

    /// derivatives() on per-arm lists of float64 arrays, read without conversion; None if they are
    /// not exactly that (then the caller checks and stacks them in Python).
    bp::object derivativesArms(
      const bp::object & q, const bp::object & v, const bp::object & tau, double alpha, double beta,
      bool baumgarte, const bp::object & wrench)
    {
      if (!(readArms(q.ptr(), chain_.nv, q_) && readArms(v.ptr(), chain_.nv, v_)
            && readArms(tau.ptr(), chain_.nv, tau_)))
        return bp::object();
      return derivativesChecked(q_, v_, tau_,
                                options(alpha, beta, baumgarte, objectWrench("GaussKernel.derivatives_arms", wrench)));
    }

    /// -> GaussSolution (fresh arrays); a solve that throws gives status KERNEL_FAILED (and last_error).
    bp::object solve(
      const CRef & q, const CRef & v, const CRef & tau, double alpha, double beta, bool baumgarte,
      const bp::object & wrench)
    {
      checkState("GaussKernel.solve", q, v, tau);
      const coop_pin::GaussOptions opt = options(alpha, beta, baumgarte, objectWrench("GaussKernel.solve", wrench));
      return solveChecked(q, v, tau, opt);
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
      const coop_pin::GaussOptions opt =
        options(alpha, beta, baumgarte, objectWrench("GaussKernel.solve_arms", wrench));
      return solveChecked(q_, v_, tau_, opt);
    }

    /// One Simulator step (step.hpp) -> StepSolution; status != 0 (then no arrays): redo the step in Python.
    bp::object step(
      const CRef & q, const CRef & v, const CRef & tau, double dt, const StepSettings & settings,
      const bp::object & wrench)
    {
      checkState("GaussKernel.step", q, v, tau);
      return stepChecked(q, v, tau, dt, settings, objectWrench("GaussKernel.step", wrench));
    }

    /// step() on per-arm lists of float64 arrays, read without conversion; None if they are not exactly that.
    bp::object stepArms(
      const bp::object & q, const bp::object & v, const bp::object & tau, double dt, const StepSettings & settings,
      const bp::object & wrench)
    {
      if (!(readArms(q.ptr(), chain_.nv, q_) && readArms(v.ptr(), chain_.nv, v_)
            && readArms(tau.ptr(), chain_.nv, tau_)))
        return bp::object();
      return stepChecked(q_, v_, tau_, dt, settings, objectWrench("GaussKernel.step_arms", wrench));
    }

    /// KnotCosts of one action model from its terms, each checked here (planner_knot.hpp): names
    /// (costs.py `name`s), weights (one per term), per-component weights, lower and upper bounds
    /// (empty for a weighted quadratic, else those of its barrier), targets (knotTargetSize).
    KnotCostsHandle knotCosts(
      const bp::list & names, const Eigen::VectorXd & weights, const bp::list & components, const bp::list & lower,
      const bp::list & upper, const bp::list & targets, bool terminal, double alpha, double beta, bool baumgarte) const
    {
      const char * where = "GaussKernel.knot_costs";
      const Eigen::Index T = bp::len(names), nv = model_.nv, N = Eigen::Index(chain_.arms());
      requireSize(where, "weights", weights, T);
      const std::pair<const char *, const bp::list *> lists[] = {
        {"components", &components}, {"lower", &lower}, {"upper", &upper}, {"targets", &targets}};
      for (const auto & [arg, list] : lists)
        if (bp::len(*list) != T)
          badArgument(where, arg, "has " + std::to_string(bp::len(*list)) + " entries, expected one per term ("
                                    + std::to_string(T) + ")");
      KnotCostsHandle h;
      h.nv = nv;
      h.arms = N;
      h.costs.terminal = terminal;
      h.costs.options = options(alpha, beta, baumgarte, Eigen::VectorXd());
      for (Eigen::Index j = 0; j < T; ++j)
      {
        coop_pin::KnotTerm t;
        const std::string name = bp::extract<std::string>(names[j]);
        if (!coop_pin::knotTermKind(name, t.kind))
          badArgument(where, "names[j]", "is '" + name + "', expected the name of a term of coop_pin.optimal.costs");
        if (terminal && coop_pin::knotTermReadsControl(t.kind))
          badArgument(where, "names[j]", "is '" + name + "', a term of u, expected none at a terminal knot");
        const Eigen::Index rows = coop_pin::knotTermRows(t.kind, nv, N);
        t.weight = weights[j];
        t.weights = bp::extract<Eigen::VectorXd>(components[j])();
        t.lower = bp::extract<Eigen::VectorXd>(lower[j])();
        t.upper = bp::extract<Eigen::VectorXd>(upper[j])();
        const Eigen::VectorXd target = bp::extract<Eigen::VectorXd>(targets[j])();
        requireSize(where, "components[j]", t.weights, rows);
        t.barrier = t.lower.size() > 0;
        requireSize(where, "lower[j]", t.lower, t.barrier ? rows : 0);
        requireSize(where, "upper[j]", t.upper, t.lower.size());
        requireSize(where, "targets[j]", target, coop_pin::knotTargetSize(t.kind, nv));
        if (t.kind == coop_pin::KnotTermKind::object_pose)
        {
          const Eigen::Matrix4d H = Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(target.data());
          t.pose = pinocchio::SE3(H.topLeftCorner<3, 3>(), H.topRightCorner<3, 1>());
        }
        else
          t.target = target;
        h.costs.terms.push_back(t);
      }
      coop_pin::layoutKnotCosts(h.costs);
      return h;
    }

    /// KnotBuffers on Crocoddyl's arrays of one differential action data, each checked here.
    KnotBuffers knotBuffers(
      const bp::object & xout, const bp::object & Fx, const bp::object & Fu, const bp::object & Lx,
      const bp::object & Lu, const bp::object & Lxx, const bp::object & Lxu, const bp::object & Luu) const
    {
      const npy_intp n = model_.nv;
      KnotBuffers b;
      b.nv = n;
      b.out = {columnMajorArray("xout", xout, n, -1), columnMajorArray("Fx", Fx, n, 2 * n),
               columnMajorArray("Fu", Fu, n, n),      columnMajorArray("Lx", Lx, 2 * n, -1),
               columnMajorArray("Lu", Lu, n, -1),     columnMajorArray("Lxx", Lxx, 2 * n, 2 * n),
               columnMajorArray("Lxu", Lxu, 2 * n, n), columnMajorArray("Luu", Luu, n, n)};
      return b;
    }

    /// One knot (plannerKnot) at x (2 nv,), u (nv,), written into the buffers -> the cost; NaN
    /// where the kernel leaves the knot to the reference (a non-finite x or u among them). Holds the GIL (a knot is tens of
    /// microseconds; the caller uses its own thread's kernel, as every caller does).
    double knot(const KnotCostsHandle & costs, const KnotBuffers & buffers, const CRef & x, const CRef & u,
                bool derivatives)
    {
      const char * where = "GaussKernel.knot";
      if (costs.nv != model_.nv || costs.arms != Eigen::Index(chain_.arms()))
        badArgument(where, "costs", "were made for another chain, expected this kernel's");
      if (buffers.nv != model_.nv)
        badArgument(where, "buffers", "were made for another chain, expected this kernel's");
      requireSize(where, "x", x, 2 * model_.nv);
      requireSize(where, "u", u, model_.nv);
      if (!x.allFinite() || !u.allFinite()) // a Runge-Kutta stage after a failed one: the reference says so
        return std::numeric_limits<double>::quiet_NaN();
      return coop_pin::plannerKnot(model_, data_, chain_, costs.costs, x, u, derivatives, ws_, dws_, dres_, kws_,
                                   buffers.out);
    }

    /// The message of the last exception a solve or step turned into KERNEL_FAILED.
    std::string lastError() const { return last_error_; }

    /// True when chainPasses takes the world-frame revolute recursion (RevolutePasses).
    bool revolutePasses() const { return ws_.passes.active; }

    bp::list jacobians() const
    {
      bp::list out;
      for (const auto & J : ws_.J)
        out.append(Eigen::MatrixXd(J));
      return out;
    }

    /// The batch entries' checks: Q, V, T (B, sum nv), W (B, 6) or (0, 6), all finite; threads >= 1.
    void checkBatch(const char * where, const coop_pin::RowMatrixXd & Q, const coop_pin::RowMatrixXd & V,
                    const coop_pin::RowMatrixXd & T, const coop_pin::RowMatrixXd & W, int threads) const
    {
      const Eigen::Index B = Q.rows();
      requireShape(where, "Q", Q, -1, model_.nv);
      requireShape(where, "V", V, B, model_.nv);
      requireShape(where, "T", T, B, model_.nv);
      if (W.rows() != 0)
        requireShape(where, "W", W, B, 6);
      requireShape(where, "W", W, W.rows(), 6);
      if (threads < 1)
        badArgument(where, "threads", "is " + std::to_string(threads) + ", expected >= 1");
      requireFinite(where, "Q", Q);
      requireFinite(where, "V", V);
      requireFinite(where, "T", T);
      requireFinite(where, "W", W);
    }

    /// -> BatchSolution; a row whose solve throws gets KERNEL_FAILED, the others are solved.
    bp::object solveBatch(
      const coop_pin::RowMatrixXd & Q, const coop_pin::RowMatrixXd & V, const coop_pin::RowMatrixXd & T,
      double alpha, double beta, bool baumgarte, const coop_pin::RowMatrixXd & W, int threads) const
    {
      const char * where = "GaussKernel.solve_batch";
      checkBatch(where, Q, V, T, W, threads);
      coop_pin::GaussBatch out;
      {
        NoGil release;
        coop_pin::gaussDynamicsBatch(model_, chain_, options(alpha, beta, baumgarte, Eigen::VectorXd()),
                                     {Q, V, T, W, threads}, out);
      }
      return BatchSolution({array2d(out.ddq), array2d(out.a_o), array2d(out.h), array2d(out.h_o),
                            bp::object(Eigen::VectorXi(out.status))});
    }

    /// Rows of Q, V, T (B, sum nv) -> DerivativesBatchSolution (derivatives.hpp gaussDerivativesBatch).
    bp::object derivativesBatch(
      const coop_pin::RowMatrixXd & Q, const coop_pin::RowMatrixXd & V, const coop_pin::RowMatrixXd & T,
      double alpha, double beta, bool baumgarte, const coop_pin::RowMatrixXd & W, int threads) const
    {
      const char * where = "GaussKernel.derivatives_batch";
      checkBatch(where, Q, V, T, W, threads);
      coop_pin::DerivativesBatch out;
      {
        NoGil release;
        coop_pin::gaussDerivativesBatch(model_, chain_, options(alpha, beta, baumgarte, Eigen::VectorXd()),
                                        {Q, V, T, W, threads}, out);
      }
      return DerivativesBatchSolution({array2d(out.ddq), array2d(out.a_o), array2d(out.h), array2d(out.ddq_dx),
                                       array2d(out.h_dx), array2d(out.a_o_dx), bp::object(Eigen::VectorXi(out.status))});
    }

  private:
    /// Stacked q, v, tau of size model.nv, finite.
    void checkState(const char * where, const CRef & q, const CRef & v, const CRef & tau) const
    {
      requireSize(where, "q", q, model_.nv);
      requireSize(where, "v", v, model_.nv);
      requireSize(where, "tau", tau, model_.nv);
      requireFinite(where, "q", q);
      requireFinite(where, "v", v);
      requireFinite(where, "tau", tau);
    }

    /// The object wrench argument: None (none) or a finite (6,) array.
    static Eigen::VectorXd objectWrench(const char * where, const bp::object & wrench)
    {
      if (wrench.is_none())
        return Eigen::VectorXd();
      const Eigen::VectorXd w = bp::extract<Eigen::VectorXd>(wrench)();
      requireSize(where, "object_wrench", w, 6);
      requireFinite(where, "object_wrench", w);
      return w;
    }

    bp::object solveChecked(const CRef & q, const CRef & v, const CRef & tau, const coop_pin::GaussOptions & opt)
    {
      bool failed = false;
      {
        NoGil release;
        try
        {
          coop_pin::gaussDynamics(model_, data_, chain_, opt, q, v, tau, ws_, res_);
        }
        catch (const std::exception & e)
        {
          failed = true;
          last_error_ = e.what();
        }
      }
      if (failed)
        return failedSolution();
      return result(res_);
    }

    bp::object stepChecked(
      const CRef & q, const CRef & v, const CRef & tau, double dt, const StepSettings & settings,
      const Eigen::VectorXd & w)
    {
      if (!(std::isfinite(dt) && dt > 0.))
        badArgument("GaussKernel.step", "dt", "is " + std::to_string(dt) + ", expected a finite dt > 0");
      coop_pin::GaussOptions gauss = settings.gauss;
      gauss.has_object_wrench = w.size() == 6;
      if (gauss.has_object_wrench)
        gauss.object_wrench = w;
      bool failed = false;
      {
        NoGil release;
        try
        {
          coop_pin::simulatorStep(model_, data_, chain_, gauss, settings.step, q, v, tau, dt, step_ws_, step_);
        }
        catch (const std::exception & e)
        {
          failed = true;
          last_error_ = e.what();
        }
      }
      if (failed)
        step_.status = coop_pin::KERNEL_FAILED;
      if (step_.status) // the step stopped where it flagged: q, v and the first stage may not be written
        return StepSolution({bp::object(), bp::object(), bp::object(), bp::object(step_.status)});
      ArrayPack pack(2 * model_.nv + resultSize());
      bp::list q_next = pack.perArm(chain_, step_.q), v_next = pack.perArm(chain_, step_.v);
      return StepSolution({q_next, v_next, result(step_.first, pack), bp::object(step_.status)});
    }

    /// A GaussSolution of status KERNEL_FAILED, no arrays.
    static bp::object failedSolution()
    {
      const bp::object none;
      return GaussSolution({none, none, none, none, none, none, bp::object(int(coop_pin::KERNEL_FAILED)), bp::list()});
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
        return view(dst, rows, cols);
      }

      /// The next slice as a (rows, cols) array holding columns [col, col + cols) of the row-major
      /// (rows, stride) matrix at src.
      bp::object addColumns(npy_intp rows, npy_intp stride, npy_intp col, npy_intp cols, const double * src)
      {
        if (used_ + rows * cols > size_)
          throw std::logic_error("coop_pin: ArrayPack too small");
        double * dst = data_ + used_;
        for (npy_intp r = 0; r < rows; ++r)
          std::memcpy(dst + r * cols, src + r * stride + col, sizeof(double) * std::size_t(cols));
        used_ += rows * cols;
        return view(dst, rows, cols);
      }

      /// Arm i's segment of a stacked vector x as its own array, for every arm.
      bp::list perArm(const coop_pin::ChainConstants & chain, const Eigen::VectorXd & x)
      {
        if (x.size() != chain.offset.back() + chain.nv.back())
          throw std::logic_error("coop_pin: a stacked vector of another size than the chain's");
        bp::list out;
        for (std::size_t i = 0; i < chain.arms(); ++i)
          out.append(add(chain.nv[i], 0, x.data() + chain.offset[i]));
        return out;
      }

    private:
      /// An array of shape (rows,) (cols == 0) or (rows, cols) on dst, inside the buffer (its base).
      bp::object view(double * dst, npy_intp rows, npy_intp cols)
      {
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

      bp::object base_;
      double * data_ = nullptr;
      npy_intp size_, used_ = 0;
    };

    /// gaussDerivatives at checked inputs -> DerivativesSolution, each partial split into its
    /// (dq | dv | dtau) column blocks (C-contiguous arrays, views of one buffer).
    bp::object derivativesChecked(const CRef & q, const CRef & v, const CRef & tau, const coop_pin::GaussOptions & opt)
    {
      bool failed = false;
      {
        NoGil release;
        try
        {
          coop_pin::gaussDerivatives(model_, data_, chain_, opt, q, v, tau, ws_, dws_, dres_);
        }
        catch (const std::exception & e)
        {
          failed = true;
          last_error_ = e.what();
        }
      }
      const int status = failed ? int(coop_pin::KERNEL_FAILED) : dres_.values.status;
      bp::list flagged;
      const bp::object none;
      if (status & (coop_pin::OBJECT_NOT_SPD | coop_pin::KERNEL_FAILED))
        return DerivativesSolution(
          {none, none, none, none, none, none, none, none, none, none, none, none, bp::object(status), flagged});
      for (int i : dres_.values.flagged)
        flagged.append(i);
      const npy_intp n = model_.nv, N = static_cast<npy_intp>(chain_.arms());
      ArrayPack pack(n + 6 + 6 * N + 3 * n * (n + 6 * N + 6));
      bp::object ddq = pack.add(n, 0, dres_.values.ddq.data()), a_o = pack.add(6, 0, dres_.values.a_o.data());
      bp::object h = pack.add(N, 6, dres_.values.h.data()); // 6 x N column-major: the (N, 6) row-major array
      const auto split = [&](const coop_pin::RowMatrixXd & x, npy_intp block)
      { return pack.addColumns(x.rows(), 3 * n, block * n, n, x.data()); };
      return DerivativesSolution({ddq, a_o, h, split(dres_.ddq_dx, 0), split(dres_.ddq_dx, 1), split(dres_.ddq_dx, 2),
                                  split(dres_.h_dx, 0), split(dres_.h_dx, 1), split(dres_.h_dx, 2),
                                  split(dres_.a_o_dx, 0), split(dres_.a_o_dx, 1), split(dres_.a_o_dx, 2),
                                  bp::object(status), flagged});
    }

    /// Doubles of one result(): ddq, a_o, h, h_o, a, K.
    npy_intp resultSize() const { return model_.nv + 6 + 6 * npy_intp(chain_.arms()) * 2 + 6 + 36; }

    bp::object result(const coop_pin::GaussResult & r) const
    {
      ArrayPack pack(resultSize());
      return result(r, pack);
    }

    bp::object result(const coop_pin::GaussResult & r, ArrayPack & pack) const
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
      return GaussSolution({ddq, a_o, h, h_o, a, Kp, bp::object(r.status), flagged});
    }

    pinocchio::Model model_;
    pinocchio::Data data_;
    Eigen::VectorXd q_, v_, tau_; // inputs of solveArms
    coop_pin::ChainConstants chain_;
    coop_pin::GaussWorkspace ws_;
    coop_pin::GaussResult res_;
    coop_pin::StepWorkspace step_ws_;
    coop_pin::StepResult step_;
    coop_pin::DerivativesWorkspace dws_;
    coop_pin::DerivativesResult dres_;
    coop_pin::KnotWorkspace kws_;
    std::string last_error_;
  };

  // ---- Lemma 3's per-sample terms (lemma3.hpp) ----

  /// None or a pinocchio.Model -> nullptr or a pointer to the C++ model inside the Python object.
  const pinocchio::Model * optionalModel(const bp::object & model)
  {
    if (model.is_none())
      return nullptr;
    return &static_cast<const pinocchio::Model &>(bp::extract<const pinocchio::Model &>(model));
  }

  /// The Lemma3Models of lemma3_terms' and lemma3_models' arguments, each checked (`where` names the call).
  coop_pin::Lemma3Models checkedLemma3Models(
    const char * where, const pinocchio::Model & true_lo, const bp::object & true_hi, const bp::object & estimate,
    double c, const bp::object & gamma, const coop_pin::RowMatrixXd & Q, const coop_pin::RowMatrixXd & V,
    const Eigen::VectorXd & t)
  {
    const coop_pin::Lemma3Models models{&true_lo, optionalModel(true_hi), optionalModel(estimate), c,
                                        optionalModel(gamma)};
    const Eigen::Index B = Q.rows(), n = true_lo.nv;
    if (n < coop_pin::LEMMA3_MIN_NV || n > coop_pin::LEMMA3_MAX_NV || true_lo.nq != n)
      badArgument(where, "true_lo", "has nq = " + std::to_string(true_lo.nq) + ", nv = " + std::to_string(n)
                                      + ", expected nq = nv in [LEMMA3_MIN_NV, LEMMA3_MAX_NV]");
    const std::pair<const char *, const pinocchio::Model *> others[] = {
      {"true_hi", models.true_hi}, {"estimate", models.estimate}, {"gamma", models.gamma}};
    for (const auto & [arg, m] : others)
      if (m && (m->nq != n || m->nv != n))
        badArgument(where, arg, "has nq = " + std::to_string(m->nq) + ", nv = " + std::to_string(m->nv)
                                  + ", expected those of true_lo, " + std::to_string(n));
    requireShape(where, "Q", Q, -1, n);
    requireShape(where, "V", V, B, n);
    if (models.true_hi)
    {
      requireSize(where, "t", t, B);
      try
      {
        coop_pin::lemma3Payload(true_lo, *models.true_hi);
      }
      catch (const std::invalid_argument & e)
      {
        badArgument(where, "true_hi", std::string("is not true_lo with a payload: ") + e.what());
      }
    }
    requireFinite(where, "Q", Q);
    requireFinite(where, "V", V);
    requireFinite(where, "t", t);
    if (!std::isfinite(c))
      badArgument(where, "c", "is not finite");
    return models;
  }

  /// lemma3Terms -> Lemma3Solution (terms, status); each argument checked before any work.
  bp::object pyLemma3Terms(
    const pinocchio::Model & true_lo, const bp::object & true_hi, const bp::object & estimate, double c,
    const bp::object & gamma, const coop_pin::RowMatrixXd & Q, const coop_pin::RowMatrixXd & V,
    const Eigen::VectorXd & t, int threads, bool eigenvalues, bool portable)
  {
    const coop_pin::Lemma3Models models = checkedLemma3Models("lemma3_terms", true_lo, true_hi, estimate, c, gamma,
                                                              Q, V, t);
    if (threads < 1)
      badArgument("lemma3_terms", "threads", "is " + std::to_string(threads) + ", expected >= 1");
    coop_pin::RowMatrixXd out;
    Eigen::VectorXi status;
    {
      NoGil release;
      coop_pin::lemma3Terms(models, Q, V, t, threads, out, status, eigenvalues, portable);
    }
    return Lemma3Solution({array2d(out), bp::object(status)});
  }

  /// lemma3Models -> (Lambda (B, nv * nv), Gamma (B, nv), Lambda_hat (B, nv * nv), Gamma_hat (B, nv)).
  bp::tuple pyLemma3Models(
    const pinocchio::Model & true_lo, const bp::object & true_hi, const bp::object & estimate, double c,
    const bp::object & gamma, const coop_pin::RowMatrixXd & Q, const coop_pin::RowMatrixXd & V,
    const Eigen::VectorXd & t)
  {
    const coop_pin::Lemma3Models models = checkedLemma3Models("lemma3_models", true_lo, true_hi, estimate, c, gamma,
                                                              Q, V, t);
    coop_pin::RowMatrixXd L, G, Lh, Gh;
    {
      NoGil release;
      coop_pin::lemma3Models(models, Q, V, t, L, G, Lh, Gh);
    }
    return bp::make_tuple(array2d(L), array2d(G), array2d(Lh), array2d(Gh));
  }

  /// lemma3Floor, the arrays checked: the sum it returns.
  double pyLemma3Floor(const pinocchio::Model & model, const coop_pin::RowMatrixXd & Q, const coop_pin::RowMatrixXd & V)
  {
    const char * where = "lemma3_floor";
    requireShape(where, "Q", Q, -1, model.nv);
    requireShape(where, "V", V, Q.rows(), model.nv);
    if (model.nq != model.nv)
      badArgument(where, "model", "has nq = " + std::to_string(model.nq) + ", expected nq = nv");
    requireFinite(where, "Q", Q);
    requireFinite(where, "V", V);
    NoGil release;
    return coop_pin::lemma3Floor(model, Q, V);
  }

  /// LEMMA3_TERM_NAMES as a tuple of str: the names of the rows of Lemma3Solution.terms.
  bp::tuple lemma3TermNames()
  {
    bp::list names;
    for (const char * name : coop_pin::LEMMA3_TERM_NAMES)
      names.append(name);
    return bp::tuple(names);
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
    , ee_(checkedFrame(model_, ee_frame))
    , out_(model_)
    {
    }

    /// -> ArmTerms (wMee, J, Jdot_v, Lambda, Gamma) at (q, v).
    bp::object terms(const VecRef & q, const VecRef & v)
    {
      requireSize("ArmKernel.terms", "q", q, model_.nq);
      requireSize("ArmKernel.terms", "v", v, model_.nv);
      {
        NoGil release;
        coop_pin::armDynamicsTerms(model_, data_, ee_, q, v, out_);
      }
      return ArmTermsRecord({bp::object(out_.wMee), bp::object(Eigen::MatrixXd(out_.J)),
                             bp::object(Eigen::VectorXd(out_.acc)), bp::object(out_.M), bp::object(out_.nle)});
    }

    static pinocchio::FrameIndex checkedFrame(const pinocchio::Model & model, int ee_frame)
    {
      requireFrame("ArmKernel", "ee_frame", model, ee_frame);
      return static_cast<pinocchio::FrameIndex>(ee_frame);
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
           "-> ArmTerms (wMee, J (6, nv), Jdot_v (6,), Lambda (nv, nv) symmetric, Gamma (nv,)) at (q (nq,), v (nv,)).");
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
      const Eigen::MatrixXd & M_inv, const Eigen::MatrixXd & D, const Eigen::VectorXd & scalars,
      coop_pin::FeedForward feedforward, bool dynamic_inverse, bool wrench_feedforward)
    : arm_(arm)
    , arm_data_(arm_)
    , model_(model)
    , model_data_(model_)
    , ee_(static_cast<pinocchio::FrameIndex>(ee_frame))
    , same_model_(same_model)
    , ws_(arm_, model_)
    {
      const char * where = "PositionImpedanceKernel";
      requireFrame(where, "ee_frame", arm_, ee_frame);
      if (model_.nv != arm_.nv || model_.nq != arm_.nq || arm_.nq != arm_.nv)
        badArgument(where, "model", "has nq = " + std::to_string(model_.nq) + ", nv = " + std::to_string(model_.nv)
                                      + ", expected those of arm, nq = nv = " + std::to_string(arm_.nv));
      requireShape(where, "M_inv", M_inv, 6, 6);
      requireShape(where, "D", D, 6, 6);
      requireSize(where, "scalars", scalars, 7); // (k, kappa, kp, kd, null_k, null_d, dt)
      s_.M_inv = M_inv;
      s_.D = D;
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

    /// -> ImpedancePeriod (tau, a_cmd, q_cmd and v_cmd after the period).
    bp::object period(
      const VecRef & q, const VecRef & v, const VecRef & h, const pinocchio::SE3 & wMdes, const VecRef & twist_d,
      const VecRef & acc_d, const VecRef & h_d, const VecRef & q_cmd, const VecRef & v_cmd, const VecRef & rest)
    {
      const char * where = "PositionImpedanceKernel.period";
      const Eigen::Index nv = arm_.nv;
      const std::pair<const char *, const VecRef *> joints[] = {
        {"q", &q}, {"v", &v}, {"q_cmd", &q_cmd}, {"v_cmd", &v_cmd}, {"rest", &rest}};
      for (const auto & [arg, x] : joints)
        requireSize(where, arg, *x, nv);
      const std::pair<const char *, const VecRef *> spatial[] = {
        {"h", &h}, {"twist_d", &twist_d}, {"acc_d", &acc_d}, {"h_d", &h_d}};
      for (const auto & [arg, x] : spatial)
        requireSize(where, arg, *x, 6);
      {
        NoGil release;
        const coop_pin::PositionImpedanceInput in{q, v, h, wMdes, twist_d, acc_d, h_d, q_cmd, v_cmd, rest};
        coop_pin::positionImpedancePeriod(arm_, arm_data_, ee_, model_, model_data_, same_model_, s_, in, ws_, out_);
      }
      return ImpedancePeriod({bp::object(out_.tau), bp::object(out_.a_cmd), bp::object(out_.q_cmd),
                              bp::object(out_.v_cmd)});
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
               const Eigen::MatrixXd &, const Eigen::VectorXd &, coop_pin::FeedForward, bool, bool>(
        bp::args("self", "arm", "ee_frame", "model", "same_model", "M_inv", "D", "scalars", "feedforward",
                 "dynamic_inverse", "wrench_feedforward"),
        "M_inv, D (6, 6); scalars: (k, kappa, kp, kd, null_k, null_d, dt); feedforward: a FeedForward."))
      .def("period", &PositionImpedanceKernel::period,
           bp::args("self", "q", "v", "h", "wMdes", "twist_d", "acc_d", "h_d", "q_cmd", "v_cmd", "rest"),
           "-> ImpedancePeriod (tau, a_cmd, q_cmd, v_cmd after the period); joint vectors (nv,), the others (6,).");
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
      const char * where = "CoordinatorKernel";
      const Eigen::Index N = o_r.rows();
      if (N < 1)
        badArgument(where, "o_r", "has no rows, expected one grasp vector per arm");
      requireShape(where, "inertia", inertia, 3, 3);
      requireSize(where, "gravity", gravity, 3);
      requireShape(where, "o_r", o_r, N, 3);
      requireShape(where, "o_R", o_R, 3 * N, 3);
      requireShape(where, "offsets", offsets, N, 3);
      requireShape(where, "pinv_o", pinv_o, 6 * N, 6);
      requireShape(where, "h_int_o", h_int_o, h_int_o.rows() == 0 ? 0 : N, 6);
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

    /// -> CoordinatorSetpoints (list of N wMee_i^d, twists (N, 6), accelerations (N, 6), wrenches (N, 6)).
    bp::object setpoints(const pinocchio::SE3 & wMo, const VecRef & twist_o, const VecRef & acc_o)
    {
      requireSize("CoordinatorKernel.setpoints", "twist_o", twist_o, 6);
      requireSize("CoordinatorKernel.setpoints", "acc_o", acc_o, 6);
      {
        NoGil release;
        coop_pin::coordinatorSetpoints(c_, wMo, twist_o, acc_o, out_);
      }
      bp::list poses;
      for (const auto & M : out_.poses)
        poses.append(M);
      const Eigen::MatrixXd twist = out_.twist, acc = out_.acc, wrench = out_.wrench;
      return CoordinatorSetpointsRecord({poses, bp::object(twist), bp::object(acc), bp::object(wrench)});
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
           "-> CoordinatorSetpoints (list of N SE3 wMee_i^d, twists (N, 6), accelerations (N, 6), wrenches h_i^d "
           "(N, 6)); twist_o, acc_o (6,).");
  }
} // namespace

BOOST_PYTHON_MODULE(_kernels)
{
  bp::import("pinocchio"); // registers the converters of pinocchio.Model
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<coop_pin::RowMatrixXd>();
  eigenpy::enableEigenPySpecific<Eigen::VectorXi>();
  bp::scope().attr("pinocchio_version") = PINOCCHIO_VERSION;

  const auto record = [](RecordType & type, const char * qualified, const char * doc, RecordField * fields)
  { type.expose(qualified, doc, fields); };
  record(GaussSolution, "coop_pin.kernels._kernels.GaussSolution", "One Gauss solve (GaussKernel.solve).",
         GAUSS_SOLUTION_FIELDS);
  record(StepSolution, "coop_pin.kernels._kernels.StepSolution", "One Simulator step (GaussKernel.step).",
         STEP_SOLUTION_FIELDS);
  record(DerivativesSolution, "coop_pin.kernels._kernels.DerivativesSolution",
         "The Gauss solve and its exact partials (GaussKernel.derivatives).", DERIVATIVES_SOLUTION_FIELDS);
  record(DerivativesBatchSolution, "coop_pin.kernels._kernels.DerivativesBatchSolution",
         "The derivatives at B states (GaussKernel.derivatives_batch).", DERIVATIVES_BATCH_FIELDS);
  record(BatchSolution, "coop_pin.kernels._kernels.BatchSolution", "Gauss at B states (GaussKernel.solve_batch).",
         BATCH_SOLUTION_FIELDS);
  record(Lemma3Solution, "coop_pin.kernels._kernels.Lemma3Solution", "Lemma 3's terms at B samples (lemma3_terms).",
         LEMMA3_SOLUTION_FIELDS);
  record(ArmTermsRecord, "coop_pin.kernels._kernels.ArmTerms", "One arm's model terms (ArmKernel.terms).",
         ARM_TERMS_FIELDS);
  record(ImpedancePeriod, "coop_pin.kernels._kernels.ImpedancePeriod",
         "One period of position-based impedance (PositionImpedanceKernel.period).", IMPEDANCE_PERIOD_FIELDS);
  record(CoordinatorSetpointsRecord, "coop_pin.kernels._kernels.CoordinatorSetpoints",
         "The coordinator's setpoints (CoordinatorKernel.setpoints).", COORDINATOR_SETPOINTS_FIELDS);
  bp::enum_<coop_pin::GaussStatus>("GaussStatus", "Status bits of a Gauss solve, step or batch row (gauss.hpp).")
    .value("CHECK_REGULARITY", coop_pin::CHECK_REGULARITY)
    .value("SINGULAR_C", coop_pin::SINGULAR_C)
    .value("OBJECT_NOT_SPD", coop_pin::OBJECT_NOT_SPD)
    .value("KERNEL_FAILED", coop_pin::KERNEL_FAILED);
  bp::enum_<coop_pin::Lemma3Status>("Lemma3Status", "Status bits of one Lemma 3 sample (lemma3.hpp).")
    .value("NOT_SPD", coop_pin::LEMMA3_NOT_SPD)
    .value("FAILED", coop_pin::LEMMA3_FAILED);
  bp::enum_<coop_pin::FeedForward>("FeedForward",
                                   "PositionBasedImpedance's feed-forward modes (position_impedance.hpp).")
    .value("motion", coop_pin::FeedForward::motion)
    .value("full", coop_pin::FeedForward::full)
    .value("none", coop_pin::FeedForward::none);

  bp::class_<StepSettings>("StepSettings", "Options of a Simulator's steps (make them with step_settings).",
                           bp::no_init);
  bp::def("step_settings", &stepSettings,
          bp::args("rk4", "project", "project_tol", "max_iter", "mu0", "mu_scale", "alpha", "beta", "baumgarte"),
          "StepSettings: RK4 (else semi-implicit Euler), projection and its IK tolerance, steps and damping, "
          "Baumgarte gains.");
  bp::class_<KnotCostsHandle>("KnotCosts", "The cost terms of one planner action model (GaussKernel.knot_costs).",
                              bp::no_init);
  bp::class_<KnotBuffers>("KnotBuffers",
                          "Crocoddyl's arrays of one knot's data, written in place (GaussKernel.knot_buffers); "
                          "valid while those arrays' memory lives.",
                          bp::no_init);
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
         "-> GaussSolution at q, v, tau (sum nv,) each, finite; object_wrench None or (6,).")
    .def("solve_arms", &GaussKernel::solveArms,
         bp::args("self", "q", "v", "tau", "alpha", "beta", "baumgarte", "object_wrench"),
         "solve() on lists of N float64 (nv_i,) arrays; None if the inputs are anything else or not finite.")
    .def("derivatives", &GaussKernel::derivatives,
         bp::args("self", "q", "v", "tau", "alpha", "beta", "baumgarte", "object_wrench"),
         "-> DerivativesSolution at q, v, tau (sum nv,) each, finite; object_wrench None or (6,).")
    .def("derivatives_arms", &GaussKernel::derivativesArms,
         bp::args("self", "q", "v", "tau", "alpha", "beta", "baumgarte", "object_wrench"),
         "derivatives() on lists of N float64 (nv_i,) arrays; None if the inputs are anything else or not finite.")
    .def("derivatives_batch", &GaussKernel::derivativesBatch,
         bp::args("self", "Q", "V", "T", "alpha", "beta", "baumgarte", "W", "threads"),
         "Rows of Q, V, T (B, sum nv), finite -> DerivativesBatchSolution; W (B, 6) object wrenches or (0, 6) for "
         "none; threads >= 1.")
    .def("step", &GaussKernel::step, bp::args("self", "q", "v", "tau", "dt", "settings", "object_wrench"),
         "One Simulator step -> StepSolution; status != 0: redo the step in Python.")
    .def("step_arms", &GaussKernel::stepArms, bp::args("self", "q", "v", "tau", "dt", "settings", "object_wrench"),
         "step() on lists of N float64 (nv_i,) arrays; None if the inputs are anything else or not finite.")
    .add_property("revolute_passes", &GaussKernel::revolutePasses,
                  "True when every joint is revolute and the passes run in world axes on 3-vectors, "
                  "False on Pinocchio's kinematics (any other joint type).")
    .add_property("last_error", &GaussKernel::lastError,
                  "The message of the last exception that a solve or step reported as KERNEL_FAILED.")
    .def("jacobians", &GaussKernel::jacobians, bp::arg("self"),
         "EE Jacobians J_i (6, nv_i), world axes, of the last solve.")
    .def("knot_costs", &GaussKernel::knotCosts,
         bp::args("self", "names", "weights", "components", "lower", "upper", "targets", "terminal", "alpha", "beta",
                  "baumgarte"),
         "-> KnotCosts of the terms named `names` (coop_pin.optimal.costs), weights (T,), per-component weights, "
         "bounds ((0,) for a weighted quadratic) and targets (ObjectPose: wMo_d homogeneous (4, 4) raveled; "
         "ObjectTwist: (6,); StateRegularization: (2 nv,); else (0,)) per term; Baumgarte gains.")
    .def("knot_buffers", &GaussKernel::knotBuffers,
         bp::args("self", "xout", "Fx", "Fu", "Lx", "Lu", "Lxx", "Lxu", "Luu"),
         "-> KnotBuffers on a differential action data's arrays (writable, Fortran-ordered float64).")
    .def("knot", &GaussKernel::knot, bp::args("self", "costs", "buffers", "x", "u", "derivatives"),
         "The planner's knot at x (2 nv,), u (nv,) into the buffers: xout, and with derivatives Fx, Fu, Lx, Lu, Lxx, "
         "Lxu, Luu -> the cost; NaN (nothing written) where the reference must decide the knot.")
    .def("solve_batch", &GaussKernel::solveBatch,
         bp::args("self", "Q", "V", "T", "alpha", "beta", "baumgarte", "W", "threads"),
         "Rows of Q, V, T (B, sum nv), finite -> BatchSolution; W (B, 6) object wrenches or (0, 6) for none; "
         "threads >= 1.");

  bp::scope().attr("LEMMA3_MIN_NV") = coop_pin::LEMMA3_MIN_NV;
  bp::scope().attr("LEMMA3_MAX_NV") = coop_pin::LEMMA3_MAX_NV;
  bp::scope().attr("LEMMA3_TERMS") = lemma3TermNames();
  bp::def("lemma3_terms", &pyLemma3Terms,
          (bp::arg("true_lo"), bp::arg("true_hi"), bp::arg("estimate"), bp::arg("c"), bp::arg("gamma"), bp::arg("Q"),
           bp::arg("V"), bp::arg("t"), bp::arg("threads"), bp::arg("eigenvalues") = true, bp::arg("portable") = false),
          "Lemma 3's terms at the rows of Q, V (B, nv) -> Lemma3Solution: terms (len(LEMMA3_TERMS), B), rows named "
          "by LEMMA3_TERMS (the fields of robust.terms.ModelErrorTerms), and a Lemma3Status per sample. True "
          "model: true_lo, interpolated to true_hi (or None) at the payload fractions t (B,); Lambda_hat from "
          "estimate's crba (None: c I), Gamma_hat from gamma's rnea (None: "
          "0). On `threads` threads, each with its own Data. eigenvalues=False: only the rows phi, inv_phi and "
          "inv_phi_weighted (the terms of Gamma and Gamma_hat, same values), the others NaN. portable=True: "
          "the build's default instruction set even where lemma3_avx2() (the same bits).");
  bp::def("lemma3_avx2", &coop_pin::lemma3Avx2,
          "Whether lemma3_terms runs the AVX2 copy of its block code (this build is g++ on x86-64 "
          "and this CPU has AVX2); it gives the portable copy's bits.");
  bp::def("lemma3_models", &pyLemma3Models, bp::args("true_lo", "true_hi", "estimate", "c", "gamma", "Q", "V", "t"),
          "The models lemma3_terms computes its terms from, on this thread -> (Lambda (B, nv * nv), Gamma (B, nv), "
          "Lambda_hat (B, nv * nv), Gamma_hat (B, nv)), row-major per sample; arguments as lemma3_terms'. For "
          "checking the kernel's passes against Pinocchio's crba and rnea.");
  bp::def("lemma3_floor", &pyLemma3Floor, bp::args("model", "Q", "V"),
          "Pinocchio's crba and rnea(q, v, 0) of `model` at each row of Q, V (B, nv), on this thread (the floor "
          "of lemma3_terms' per-sample cost, benchmarks/bench_sweep.py); returns the sum of every M[0, 0] and "
          "tau[0].");
  exposeArmKernel();
  exposePositionImpedanceKernel();
  exposeCoordinatorKernel();
}
