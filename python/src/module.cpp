// The Python module `cannula` (its compiled part, cannula._cannula): the C++ API with numpy
// arrays in and out, SI units (m, rad, s) and the C++ semantics. python/cannula/__init__.py
// re-exports it and documents the module; every function's docstring below says its units and
// frames.
//
// Threads: every call that may run long (batch forward kinematics, IK, planning, validation,
// task runs, design evaluations) releases the GIL, so several Python threads can run them at
// once. The objects bound here follow the C++ thread contracts: a Robot (RobotModel) and a Scene
// are immutable and may be shared by any number of threads; each call makes its own per-call
// state (KinematicsData, checkers).
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cannula/calibration/bifurcation_fit.hpp"
#include "cannula/calibration/measurement_files.hpp"
#include "cannula/calibration/shape_fit.hpp"
#include "cannula/design/design.hpp"
#include "cannula/environment/capsules.hpp"
#include "cannula/environment/plausibility.hpp"
#include "cannula/environment/scene.hpp"
#include "cannula/environment/tube_mesh.hpp"
#include "cannula/error.hpp"
#include "cannula/io/atomic_file.hpp"
#include "cannula/io/design_space_file.hpp"
#include "cannula/io/file_digest.hpp"
#include "cannula/io/length_unit.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/io/scene_file.hpp"
#include "cannula/io/task_file.hpp"
#include "cannula/kinematics/cosserat.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/kinematics/inverse_kinematics.hpp"
#include "cannula/kinematics/jacobian.hpp"
#include "cannula/kinematics/stability.hpp"
#include "cannula/planning/diagnosis.hpp"
#include "cannula/planning/ompl_setup.hpp"
#include "cannula/planning/planner.hpp"
#include "cannula/planning/task_runner.hpp"
#include "cannula/planning/trajectory.hpp"
#include "cannula/planning/viewer.hpp"
#include "failure_json.hpp"

namespace py = pybind11;
namespace ck = cannula::kinematics;
namespace ce = cannula::environment;
namespace cp = cannula::planning;
using cannula::Error;

namespace {

// Holders of the bound immutable objects (pybind11 wants a non-const element type; nothing
// here mutates them).
using RobotPtr = std::shared_ptr<ck::RobotModel>;
using ScenePtr = std::shared_ptr<ce::Scene>;

// --- interrupts ------------------------------------------------------------------------------

/// Ctrl-C during a long call made with the GIL released (plan, run_tasks, design_robot): the
/// library's should_stop polls this. On the thread that made the call, at most every 50 ms, it
/// takes the GIL and runs Python's signal handlers (PyErr_CheckSignals); a handler that raised
/// (SIGINT: KeyboardInterrupt) stops the query, every worker thread reads the same flag, and
/// rethrow() raises the exception once the call has returned. Python runs handlers only in its
/// main thread: a call from another thread is not interrupted.
class InterruptPoll {
 public:
  InterruptPoll() : state_(std::make_shared<State>()) {}
  std::function<bool()> poll() const {
    return [state = state_] {
      if (state->raised.load()) return true;
      if (std::this_thread::get_id() != state->caller) return false;
      const auto now = std::chrono::steady_clock::now();
      if (now - state->last < std::chrono::milliseconds(50)) return false;
      state->last = now;
      py::gil_scoped_acquire gil;
      if (PyErr_CheckSignals() != 0) state->raised.store(true);
      return state->raised.load();
    };
  }
  /// Raises the handler's exception (with the GIL held) when the call was interrupted.
  void rethrow() const {
    if (state_->raised.load()) throw py::error_already_set();
  }

 private:
  struct State {
    std::atomic<bool> raised{false};
    std::thread::id caller = std::this_thread::get_id();
    std::chrono::steady_clock::time_point last = std::chrono::steady_clock::now();
  };
  std::shared_ptr<State> state_;
};

// --- conversions -----------------------------------------------------------------------------

ck::TubeVector tubeVector(const Eigen::VectorXd& v, int n, const char* what) {
  if (v.size() != n) {
    throw Error(std::string(what) + ": expected " + std::to_string(n) +
                " values (one per tube), got " + std::to_string(v.size()));
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(v[i])) {
      throw Error(std::string(what) + ": expected finite values, got a non-finite entry at index " +
                  std::to_string(i));
    }
  }
  return ck::TubeVector(v);
}

Eigen::VectorXd vec(const ck::TubeVector& v) { return Eigen::VectorXd(v); }

ck::Configuration configuration(const ck::RobotModel& m, const Eigen::VectorXd& translation,
                                const Eigen::VectorXd& rotation, const char* what_t = "translation",
                                const char* what_r = "rotation") {
  ck::Configuration q;
  q.translation = tubeVector(translation, m.tubeCount(), what_t);
  q.rotation = tubeVector(rotation, m.tubeCount(), what_r);
  return q;
}

Eigen::Vector3d point3(const Eigen::VectorXd& v, const char* what) {
  if (v.size() != 3 || !v.allFinite()) {
    throw Error(std::string(what) + ": expected 3 finite values (x, y, z), got " +
                std::to_string(v.size()) + (v.allFinite() ? " values" : " values, not all finite"));
  }
  return Eigen::Vector3d(v);
}

/// A pose from Python: the file formats' rule (io::rigidTransformFromMatrix: within 1e-5 of a
/// rigid transform, re-orthonormalised), so a pose that loads from a task or scene file loads
/// here too.
Eigen::Isometry3d isometry(const Eigen::Matrix4d& m, const char* what) {
  if (!m.allFinite()) throw Error(std::string(what) + ": expected finite entries");
  return cannula::io::rigidTransformFromMatrix(m, what);
}

py::object jsonToPython(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(
      j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
}

// --- pickling --------------------------------------------------------------------------------

/// A robot's pickled state: its RobotSpec as Python values (SI, every double exact), so that
/// the copy is the same model bit for bit, with no robot file needed where it is unpickled.
py::tuple robotState(const ck::RobotModel& r) {
  const ck::RobotSpec spec = r.spec();
  py::list tubes;
  for (const ck::TubeSpec& t : spec.tubes) {
    py::list sections;
    for (const ck::Section& c : t.sections) sections.append(py::make_tuple(c.length, c.curvature));
    tubes.append(py::make_tuple(
        t.name, t.outer_diameter, t.inner_diameter, t.youngs_modulus, t.shear_modulus, sections,
        t.transmission_length ? py::cast(*t.transmission_length) : py::none(), t.rotation_min,
        t.rotation_max));
  }
  return py::make_tuple(1, spec.name, static_cast<int>(spec.torsion),
                        spec.cosserat.steps_per_radian, spec.cosserat.max_step,
                        spec.cosserat.curved_torsion_scale, tubes);
}

/// The RobotSpec of a pickled robot (robotState); cannula.Error when the state is not one.
ck::RobotSpec robotSpecOfState(const py::tuple& s) {
  if (s.size() != 7 || s[0].cast<int>() != 1)
    throw Error("a pickled Robot: expected the state of this version of cannula");
  ck::RobotSpec spec;
  spec.name = s[1].cast<std::string>();
  const int torsion = s[2].cast<int>();
  if (torsion < 0 || torsion > static_cast<int>(ck::TorsionModel::Cosserat))
    throw Error("a pickled Robot: unknown torsion model " + std::to_string(torsion));
  spec.torsion = static_cast<ck::TorsionModel>(torsion);
  spec.cosserat.steps_per_radian = s[3].cast<double>();
  spec.cosserat.max_step = s[4].cast<double>();
  spec.cosserat.curved_torsion_scale = s[5].cast<double>();
  for (const py::handle h : s[6].cast<py::list>()) {
    const py::tuple t = h.cast<py::tuple>();
    ck::TubeSpec tube;
    tube.name = t[0].cast<std::string>();
    tube.outer_diameter = t[1].cast<double>();
    tube.inner_diameter = t[2].cast<double>();
    tube.youngs_modulus = t[3].cast<double>();
    tube.shear_modulus = t[4].cast<double>();
    for (const py::handle c : t[5].cast<py::list>()) {
      const py::tuple section = c.cast<py::tuple>();
      tube.sections.push_back({section[0].cast<double>(), section[1].cast<double>()});
    }
    if (!t[6].is_none()) tube.transmission_length = t[6].cast<double>();
    tube.rotation_min = t[7].cast<double>();
    tube.rotation_max = t[8].cast<double>();
    spec.tubes.push_back(std::move(tube));
  }
  return spec;
}

/// A scene's pickled state: Scene::spec() with every file made absolute (so that it resolves
/// the same from any working directory) and the robot inline (robotState).
py::tuple sceneState(const ce::Scene& scene) {
  const cannula::io::SceneSpec spec = scene.spec();
  py::list entries;
  for (const cannula::io::SceneEntry& e : spec.environment) {
    const std::string file = e.file.empty()
                                 ? std::string()
                                 : std::filesystem::absolute(e.file).lexically_normal().string();
    entries.append(py::make_tuple(static_cast<int>(e.type), static_cast<int>(e.role), e.name, file,
                                  e.length_unit, e.metres_per_unit,
                                  Eigen::Matrix4d(e.transform.matrix()), Eigen::Vector3d(e.size),
                                  e.resolution, e.drop_degenerate));
  }
  return py::make_tuple(2, spec.source, spec.length_unit, spec.metres_per_unit,
                        robotState(scene.robot()), Eigen::Matrix4d(spec.world_from_base.matrix()),
                        entries, spec.robot_file);
}

/// What identifies a scene's walls and octrees for the unpickling cache: every entry's fields
/// and, for a file, its size and modification time (a file changed since is read again).
std::string environmentKey(const cannula::io::SceneSpec& spec) {
  std::ostringstream k;
  k.precision(17);
  k << spec.source << '\n' << spec.length_unit << ' ' << spec.metres_per_unit << '\n';
  for (const cannula::io::SceneEntry& e : spec.environment) {
    k << static_cast<int>(e.type) << ' ' << static_cast<int>(e.role) << ' ' << e.name << '\n'
      << e.file << '\n'
      << e.length_unit << ' ' << e.metres_per_unit << ' ' << e.resolution << ' '
      << e.drop_degenerate << ' ' << e.size.transpose() << ' '
      << Eigen::Map<const Eigen::Matrix<double, 16, 1>>(e.transform.matrix().data()).transpose();
    std::error_code ec;
    if (!e.file.empty()) {
      k << ' ' << std::filesystem::file_size(e.file, ec) << ' '
        << std::filesystem::last_write_time(e.file, ec).time_since_epoch().count();
    }
    k << '\n';
  }
  return k.str();
}

/// A scene from its pickled state (sceneState). The walls and octrees of the last few
/// environments unpickled in this process are kept, so that the many tasks a Dask worker
/// receives with the same scene read its mesh once (keyed by environmentKey); the robot and base
/// pose are each state's own.
ScenePtr sceneOfState(const py::tuple& s) {
  if (s.size() != 8 || s[0].cast<int>() != 2)
    throw Error("a pickled Scene: expected the state of this version of cannula");
  const std::string robot_file = s[7].cast<std::string>();  // the record's, never read
  cannula::io::SceneSpec spec;
  spec.source = s[1].cast<std::string>();
  spec.length_unit = s[2].cast<std::string>();
  spec.metres_per_unit = s[3].cast<double>();
  spec.robot = robotSpecOfState(s[4].cast<py::tuple>());
  const Eigen::Matrix4d pose = s[5].cast<Eigen::Matrix4d>();
  spec.world_from_base.matrix() = pose;
  for (const py::handle h : s[6].cast<py::list>()) {
    const py::tuple t = h.cast<py::tuple>();
    cannula::io::SceneEntry e;
    e.type = static_cast<cannula::io::SceneEntry::Type>(t[0].cast<int>());
    e.role = static_cast<cannula::io::SceneRole>(t[1].cast<int>());
    e.name = t[2].cast<std::string>();
    e.file = t[3].cast<std::string>();
    e.length_unit = t[4].cast<std::string>();
    e.metres_per_unit = t[5].cast<double>();
    e.transform.matrix() = t[6].cast<Eigen::Matrix4d>();
    e.size = t[7].cast<Eigen::Vector3d>();
    e.resolution = t[8].cast<double>();
    e.drop_degenerate = t[9].cast<bool>();
    spec.environment.push_back(std::move(e));
  }
  py::gil_scoped_release release;  // meshes may take seconds to read
  auto robot = std::make_shared<const ck::RobotModel>(*spec.robot);
  static std::mutex mutex;
  static std::vector<std::pair<std::string, std::shared_ptr<const ce::Scene>>> cache;
  constexpr std::size_t kCachedEnvironments = 4;
  const std::string key = environmentKey(spec);
  std::shared_ptr<const ce::Scene> walls;
  {
    std::lock_guard<std::mutex> lock(mutex);
    for (const auto& [k, scene] : cache)
      if (k == key) walls = scene;
  }
  if (!walls) {
    walls = std::make_shared<const ce::Scene>(spec);
    std::lock_guard<std::mutex> lock(mutex);
    if (cache.size() >= kCachedEnvironments) cache.erase(cache.begin());
    cache.emplace_back(key, walls);
  }
  return std::make_shared<ce::Scene>(
      walls->withRobot(robot, robot_file).withBase(spec.world_from_base));
}

// --- forward kinematics ----------------------------------------------------------------------

/// A forward-kinematics result that keeps its equilibrium, so that the backbone can be sampled.
struct PyFk {
  RobotPtr robot;
  ck::Configuration q;
  ck::FkResult fk;
  std::shared_ptr<ck::KinematicsData> data;
};

/// An FK result outside the joint limits computed nothing: its tip, psi and margin become NaN,
/// so that a caller who does not look at the status cannot take the base pose for a tip.
ck::FkResult withoutUncomputed(ck::FkResult f) {
  if (f.status == ck::FkStatus::OutsideJointLimits) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    f.tip.matrix().setConstant(nan);
    f.psi.setConstant(nan);
    f.stability_margin = nan;
  }
  return f;
}

PyFk forwardKinematics(const RobotPtr& robot, const Eigen::VectorXd& translation,
                       const Eigen::VectorXd& rotation,
                       const std::optional<Eigen::VectorXd>& psi0) {
  PyFk r{robot, configuration(*robot, translation, rotation), {}, nullptr};
  r.data = std::make_shared<ck::KinematicsData>(*robot);
  if (psi0) {
    r.data->psi = tubeVector(*psi0, robot->tubeCount(), "psi0");
    r.data->has_solution = true;
  }
  {
    py::gil_scoped_release release;
    r.fk = ck::forwardKinematics(*robot, *r.data, r.q);
  }
  r.fk = withoutUncomputed(std::move(r.fk));
  return r;
}

/// N configurations: arrays filled in C++ with the GIL released.
py::dict forwardKinematicsBatch(
    const RobotPtr& robot, const py::array_t<double, py::array::c_style | py::array::forcecast>& t,
    const py::array_t<double, py::array::c_style | py::array::forcecast>& r, bool with_rotations) {
  const int n = robot->tubeCount();
  if (t.ndim() != 2 || r.ndim() != 2 || t.shape(1) != n || r.shape(1) != n ||
      t.shape(0) != r.shape(0)) {
    // The shapes as numpy writes them: "(2, 3) and (3, 3)".
    const auto shape = [](const py::array& a) {
      std::string text = "(";
      for (py::ssize_t d = 0; d < a.ndim(); ++d)
        text += (d ? ", " : "") + std::to_string(a.shape(d));
      return text + (a.ndim() == 1 ? ",)" : ")");
    };
    throw Error("translations, rotations: expected two (N, " + std::to_string(n) +
                ") arrays with the same N, got shapes " + shape(t) + " and " + shape(r));
  }
  const py::ssize_t N = t.shape(0);
  py::array_t<double> tips({N, py::ssize_t(3)});
  py::array_t<double> rots(with_rotations ? std::vector<py::ssize_t>{N, 3, 3}
                                          : std::vector<py::ssize_t>{0, 3, 3});
  py::array_t<double> psi({N, py::ssize_t(n)});
  py::array_t<double> margin(N);
  py::array_t<int> code(N);
  const double* tp = t.data();
  const double* rp = r.data();
  double* tipp = tips.mutable_data();
  double* rotp = rots.mutable_data();
  double* psip = psi.mutable_data();
  double* mp = margin.mutable_data();
  int* cp_ = code.mutable_data();
  {
    py::gil_scoped_release release;
    ck::KinematicsData data(*robot);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    ck::Configuration q;
    q.translation.resize(n);
    q.rotation.resize(n);
    for (py::ssize_t k = 0; k < N; ++k) {
      for (int i = 0; i < n; ++i) {
        q.translation[i] = tp[k * n + i];
        q.rotation[i] = rp[k * n + i];
      }
      if (!q.translation.allFinite() || !q.rotation.allFinite()) {
        // Non-finite: no state, reported as outside the limits with NaN values.
        cp_[k] = static_cast<int>(ck::FkStatus::OutsideJointLimits);
        std::fill(tipp + k * 3, tipp + k * 3 + 3, nan);
        if (with_rotations) std::fill(rotp + k * 9, rotp + k * 9 + 9, nan);
        std::fill(psip + k * n, psip + k * n + n, nan);
        mp[k] = nan;
        continue;
      }
      data.reset();
      const ck::FkResult f = withoutUncomputed(ck::forwardKinematics(*robot, data, q));
      cp_[k] = static_cast<int>(f.status);
      const Eigen::Matrix4d& pose = f.tip.matrix();
      for (int i = 0; i < 3; ++i) tipp[k * 3 + i] = pose(i, 3);
      if (with_rotations)
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) rotp[k * 9 + i * 3 + j] = pose(i, j);
      const bool has_psi = f.psi.size() == n;
      for (int i = 0; i < n; ++i) psip[k * n + i] = has_psi ? f.psi[i] : nan;
      mp[k] = f.stability_margin;
    }
  }
  py::list names;
  for (ck::FkStatus s :
       {ck::FkStatus::Ok, ck::FkStatus::OutsideJointLimits, ck::FkStatus::NotConverged})
    names.append(ck::toString(s));
  py::object np = py::module_::import("numpy");
  py::dict out;
  out["tip_positions"] = tips;
  if (with_rotations) out["tip_rotations"] = rots;
  out["psi"] = psi;
  out["stability_margin"] = margin;
  out["status"] = np.attr("array")(names)[code];
  out["ok"] = np.attr("equal")(code, static_cast<int>(ck::FkStatus::Ok));
  return out;
}

/// The C++ loop forward_kinematics_batch runs, timed in C++ (for bench/python_fk_bench.py).
double fkLoopSeconds(const RobotPtr& robot, const Eigen::MatrixXd& t, const Eigen::MatrixXd& r) {
  if (t.rows() != r.rows())
    throw Error("translations, rotations: expected the same number of rows, got " +
                std::to_string(t.rows()) + " and " + std::to_string(r.rows()));
  std::vector<ck::Configuration> qs;
  for (Eigen::Index k = 0; k < t.rows(); ++k)
    qs.push_back(configuration(*robot, t.row(k).transpose(), r.row(k).transpose()));
  py::gil_scoped_release release;
  ck::KinematicsData data(*robot);
  const auto t0 = std::chrono::steady_clock::now();
  // forwardKinematics is a call into the kinematics library that writes `data`: it cannot be
  // optimised away, so its results need not be kept.
  for (const ck::Configuration& q : qs) {
    data.reset();
    (void)ck::forwardKinematics(*robot, data, q);
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// --- paths -----------------------------------------------------------------------------------

py::dict pathResultDict(const ck::PathResult& p) {
  py::dict d;
  d["status"] = ck::toString(p.status);
  d["message"] = p.message;
  d["snapped"] = !p.snaps.empty();
  py::list snaps;
  for (const ck::SnapEvent& s : p.snaps) {
    py::dict e;
    e["t"] = s.t;
    e["translation"] = vec(s.at.translation);
    e["rotation"] = vec(s.at.rotation);
    e["psi_before"] = vec(s.psi_before);
    e["psi_after"] = s.psi_after.size() ? py::cast(vec(s.psi_after)) : py::none();
    e["margin_before"] = s.margin_before;
    snaps.append(e);
  }
  d["snaps"] = snaps;
  const py::ssize_t m = static_cast<py::ssize_t>(p.samples.size());
  const int n = p.final_psi.size();
  Eigen::VectorXd ts(m), margins(m);
  Eigen::MatrixXd psi(m, n);
  for (py::ssize_t k = 0; k < m; ++k) {
    ts[k] = p.samples[k].t;
    margins[k] = p.samples[k].stability_margin;
    if (p.samples[k].psi.size() == n) psi.row(k) = vec(p.samples[k].psi).transpose();
  }
  d["t"] = ts;
  d["psi"] = psi;
  d["stability_margin"] = margins;
  d["final_psi"] = vec(p.final_psi);
  d["solves"] = p.solves;
  return d;
}

// --- planning --------------------------------------------------------------------------------

struct PyPlan {
  ScenePtr scene;
  cp::PlanResult result;
  /// The query's record (what trajectory() records): planRecord of the request.
  std::optional<cp::PlanRecord> record;
};

// --- a PlanResult's pickled state ------------------------------------------------------------
// Every field of the result and of its record as plain Python values, so that an unpickled
// PlanResult answers every property and trajectory() as the original did; the scene pickles by
// reference to its files (sceneState).

/// "a pickled PlanResult: expected ..." unless `state` is a tuple of `size` entries.
py::tuple pickledTuple(const py::handle& state, std::size_t size, const char* what) {
  if (!py::isinstance<py::tuple>(state) || py::len(state) != size)
    throw Error(std::string("a pickled PlanResult: expected ") + what + " of " +
                std::to_string(size) + " entries");
  return py::reinterpret_borrow<py::tuple>(state);
}

/// A PlanResult's enums pickle by name (planning::toString), so that a state made by a build
/// whose enums are numbered otherwise is read right or refused, never misread.
template <class E>
py::str enumState(E value) {
  return py::str(cp::toString(value));
}

/// The value named `h` (enumState); cannula.Error naming it when this build has none of that
/// name.
template <class E>
E enumOfState(const py::handle& h, const char* what) {
  if (!py::isinstance<py::str>(h))
    throw Error(std::string("a pickled PlanResult: ") + what + ": expected a name, got " +
                std::string(py::str(py::type::of(h).attr("__name__"))));
  const std::string name = h.cast<std::string>();
  // Every toString names its enumerators and answers "unknown" past the last.
  for (int i = 0; i < 64; ++i) {
    const std::string known = cp::toString(static_cast<E>(i));
    if (known == "unknown") break;
    if (known == name) return static_cast<E>(i);
  }
  throw Error(std::string("a pickled PlanResult: ") + what + " \"" + name +
              "\" is not one of this version of cannula");
}

/// The version of planState's layout: a state of another version is refused.
constexpr int kPlanStateVersion = 3;

py::tuple configurationState(const ck::Configuration& q) {
  return py::make_tuple(Eigen::VectorXd(q.translation), Eigen::VectorXd(q.rotation));
}

ck::Configuration configurationOfState(const py::handle& h) {
  const py::tuple s = pickledTuple(h, 2, "a configuration");
  ck::Configuration q;
  q.translation = s[0].cast<Eigen::VectorXd>();
  q.rotation = s[1].cast<Eigen::VectorXd>();
  return q;
}

py::tuple validityState(const cp::ValidityOptions& v) {
  const ck::PathFollowOptions& f = v.follow;
  return py::make_tuple(v.min_margin, v.clearance, v.max_capsule_length, v.max_displacement,
                        v.displacement_spacing, v.max_rotation_step, v.max_translation_step,
                        f.solver.tolerance, f.solver.max_iterations, f.solver.max_step,
                        f.max_corrector_distance, f.max_psi_change, f.min_step, f.samples,
                        f.stop_at_first_snap);
}

cp::ValidityOptions validityOfState(const py::handle& h) {
  const py::tuple s = pickledTuple(h, 15, "validity options");
  cp::ValidityOptions v;
  ck::PathFollowOptions& f = v.follow;
  v.min_margin = s[0].cast<double>();
  v.clearance = s[1].cast<double>();
  v.max_capsule_length = s[2].cast<double>();
  v.max_displacement = s[3].cast<double>();
  v.displacement_spacing = s[4].cast<double>();
  v.max_rotation_step = s[5].cast<double>();
  v.max_translation_step = s[6].cast<double>();
  f.solver.tolerance = s[7].cast<double>();
  f.solver.max_iterations = s[8].cast<int>();
  f.solver.max_step = s[9].cast<double>();
  f.max_corrector_distance = s[10].cast<double>();
  f.max_psi_change = s[11].cast<double>();
  f.min_step = s[12].cast<double>();
  f.samples = s[13].cast<int>();
  f.stop_at_first_snap = s[14].cast<bool>();
  return v;
}

py::object recordState(const std::optional<cp::PlanRecord>& record) {
  if (!record) return py::none();
  const cp::PlanRecord& r = *record;
  py::list files;
  for (const cannula::io::FileDigest& f : r.files)
    files.append(py::make_tuple(f.role, f.path, f.sha256));
  const py::object direction =
      r.target.direction ? py::cast(Eigen::Vector3d(*r.target.direction)) : py::none();
  return py::make_tuple(Eigen::Vector3d(r.target.position), r.target.tolerance, direction,
                        r.target.angular_tolerance, r.seed, r.planner, r.time, r.simplify,
                        r.max_iterations, r.goal_attempts, validityState(r.validity), files,
                        r.software, r.command_line);
}

std::optional<cp::PlanRecord> recordOfState(const py::handle& h) {
  if (h.is_none()) return std::nullopt;
  const py::tuple s = pickledTuple(h, 14, "a plan record");
  cp::PlanRecord r;
  r.target.position = s[0].cast<Eigen::Vector3d>();
  r.target.tolerance = s[1].cast<double>();
  if (!s[2].is_none()) r.target.direction = s[2].cast<Eigen::Vector3d>();
  r.target.angular_tolerance = s[3].cast<double>();
  r.seed = s[4].cast<std::uint64_t>();
  r.planner = s[5].cast<std::string>();
  r.time = s[6].cast<double>();
  r.simplify = s[7].cast<bool>();
  r.max_iterations = s[8].cast<int>();
  r.goal_attempts = s[9].cast<int>();
  r.validity = validityOfState(s[10]);
  for (const py::handle f : s[11].cast<py::list>()) {
    const py::tuple t = pickledTuple(f, 3, "a file digest");
    r.files.push_back(
        {t[0].cast<std::string>(), t[1].cast<std::string>(), t[2].cast<std::string>()});
  }
  r.software = s[12].cast<std::string>();
  r.command_line = s[13].cast<std::vector<std::string>>();
  return r;
}

py::tuple failureState(const cp::FailureDiagnosis& f) {
  py::list deployments;
  for (const cp::DeploymentBlock& d : f.deployments)
    deployments.append(py::make_tuple(enumState(d.status), d.segment, d.tube));
  return py::make_tuple(enumState(f.reason), f.explanation, f.target_wall_distance, f.target_inside,
                        Eigen::Vector3d(f.closest_tip), f.closest_tip_distance, f.min_penetration,
                        f.penetration_arc_length, f.penetration_tube,
                        Eigen::Vector3d(f.penetration_point), f.penetration_axis_crosses_wall,
                        f.goal_candidates, f.valid_goals, f.wall_goals, f.unstable_goals,
                        f.ik_queries, deployments, f.target_obstacle, f.closest_tip_direction_error,
                        f.penetration_obstacle);
}

cp::FailureDiagnosis failureOfState(const py::handle& h) {
  const py::tuple s = pickledTuple(h, 20, "a failure diagnosis");
  cp::FailureDiagnosis f;
  f.reason = enumOfState<cp::FailureReason>(s[0], "failure reason");
  f.explanation = s[1].cast<std::string>();
  f.target_wall_distance = s[2].cast<double>();
  f.target_inside = s[3].cast<bool>();
  f.closest_tip = s[4].cast<Eigen::Vector3d>();
  f.closest_tip_distance = s[5].cast<double>();
  f.min_penetration = s[6].cast<double>();
  f.penetration_arc_length = s[7].cast<double>();
  f.penetration_tube = s[8].cast<int>();
  f.penetration_point = s[9].cast<Eigen::Vector3d>();
  f.penetration_axis_crosses_wall = s[10].cast<bool>();
  f.goal_candidates = s[11].cast<int>();
  f.valid_goals = s[12].cast<int>();
  f.wall_goals = s[13].cast<int>();
  f.unstable_goals = s[14].cast<int>();
  f.ik_queries = s[15].cast<int>();
  for (const py::handle d : s[16].cast<py::list>()) {
    const py::tuple t = pickledTuple(d, 3, "a deployment block");
    f.deployments.push_back(
        {enumOfState<cp::MotionStatus>(t[0], "motion status"), t[1].cast<int>(), t[2].cast<int>()});
  }
  f.target_obstacle = s[17].cast<std::string>();
  f.closest_tip_direction_error = s[18].cast<double>();
  f.penetration_obstacle = s[19].cast<std::string>();
  return f;
}

py::tuple checkState(const cp::PathCheck& c) {
  py::list checked;
  for (const cp::CheckedState& k : c.checked)
    checked.append(py::make_tuple(k.t, configurationState(k.q), Eigen::VectorXd(k.psi),
                                  Eigen::Matrix4d(k.tip.matrix()), k.stability_margin, k.clearance,
                                  k.canonical));
  return py::make_tuple(enumState(c.status), c.message, c.failed_segment, checked, c.vertex_index,
                        c.min_clearance, c.min_margin);
}

cp::PathCheck checkOfState(const py::handle& h) {
  const py::tuple s = pickledTuple(h, 7, "a path check");
  cp::PathCheck c;
  c.status = enumOfState<cp::MotionStatus>(s[0], "motion status");
  c.message = s[1].cast<std::string>();
  c.failed_segment = s[2].cast<int>();
  for (const py::handle k : s[3].cast<py::list>()) {
    const py::tuple t = pickledTuple(k, 7, "a checked state");
    cp::CheckedState state;
    state.t = t[0].cast<double>();
    state.q = configurationOfState(t[1]);
    state.psi = t[2].cast<Eigen::VectorXd>();
    state.tip.matrix() = t[3].cast<Eigen::Matrix4d>();
    state.stability_margin = t[4].cast<double>();
    state.clearance = t[5].cast<double>();
    state.canonical = t[6].cast<bool>();
    c.checked.push_back(std::move(state));
  }
  c.vertex_index = s[4].cast<std::vector<std::size_t>>();
  c.min_clearance = s[5].cast<double>();
  c.min_margin = s[6].cast<double>();
  return c;
}

py::tuple planState(const PyPlan& p) {
  const cp::PlanResult& r = p.result;
  py::list path;
  for (const ck::Configuration& q : r.path) path.append(configurationState(q));
  const py::tuple result = py::make_tuple(
      enumState(r.status), r.message, failureState(r.failure), path, checkState(r.check), r.planner,
      r.planning_time, r.goal_time, r.simplify_time, r.validation_time, r.total_time, r.goal_states,
      r.path_length, r.simplified, r.collision_checks, r.interrupted);
  return py::make_tuple(kPlanStateVersion, py::cast(p.scene), result, recordState(p.record));
}

PyPlan planOfState(const py::tuple& state) {
  if (state.size() != 4 || !py::isinstance<py::int_>(state[0]) ||
      !py::int_(kPlanStateVersion).equal(state[0]))
    throw Error("a pickled PlanResult: expected the state of this version of cannula");
  PyPlan p;
  p.scene = state[1].cast<ScenePtr>();
  const py::tuple r = pickledTuple(state[2], 16, "a result");
  cp::PlanResult& out = p.result;
  out.status = enumOfState<cp::PlanStatus>(r[0], "plan status");
  out.message = r[1].cast<std::string>();
  out.failure = failureOfState(r[2]);
  for (const py::handle q : r[3].cast<py::list>()) out.path.push_back(configurationOfState(q));
  out.check = checkOfState(r[4]);
  out.planner = r[5].cast<std::string>();
  out.planning_time = r[6].cast<double>();
  out.goal_time = r[7].cast<double>();
  out.simplify_time = r[8].cast<double>();
  out.validation_time = r[9].cast<double>();
  out.total_time = r[10].cast<double>();
  out.goal_states = r[11].cast<int>();
  out.path_length = r[12].cast<double>();
  out.simplified = r[13].cast<bool>();
  out.collision_checks = r[14].cast<std::size_t>();
  out.interrupted = r[15].cast<bool>();
  p.record = recordOfState(state[3]);
  return p;
}

struct PyTrajectory {
  cp::Trajectory t;
};

/// Throws cannula::Error "<name>: expected a positive length (m), got <v>" unless v > 0 and finite.
void requirePositiveLength(double v, const char* name) {
  if (!(v > 0.0) || !std::isfinite(v))
    throw Error(std::string(name) + ": expected a positive length (m), got " +
                cannula::numberText(v));
}

/// A Python number (anything with __float__: int, float, numpy scalars; not bool) as a double;
/// cannula::Error naming `name` otherwise.
double numberArgument(const py::handle& o, const char* name) {
  if (py::isinstance<py::bool_>(o) || !py::hasattr(o, "__float__"))
    throw Error(std::string(name) + ": expected a number, got " +
                py::str(py::type::of(o).attr("__name__")).cast<std::string>());
  return o.cast<double>();
}

/// The Python type's name of `o`, for messages.
std::string typeName(const py::handle& o) {
  return py::str(py::type::handle_of(o).attr("__name__")).cast<std::string>();
}

/// A Trajectory argument: a Trajectory object or the path of a trajectory JSON file (str or
/// os.PathLike); anything else raises cannula.Error naming `what`.
cp::Trajectory trajectoryArgument(const py::object& trajectory, const char* what = "trajectory") {
  if (py::isinstance<PyTrajectory>(trajectory)) return trajectory.cast<PyTrajectory>().t;
  const py::object os = py::module_::import("os");
  if (!py::isinstance<py::str>(trajectory) && !py::isinstance(trajectory, os.attr("PathLike")))
    throw Error(std::string(what) +
                ": expected a Trajectory or the path of a trajectory file, got " +
                typeName(trajectory));
  return cp::readTrajectoryJson(py::str(os.attr("fspath")(trajectory)).cast<std::string>());
}

/// A vector argument given as a Python object (a sequence or array of numbers); anything else
/// raises cannula.Error naming `what` (pybind11's own cast error names nothing).
Eigen::VectorXd vectorArgument(const py::object& o, const char* what) {
  try {
    return o.cast<Eigen::VectorXd>();
  } catch (const py::cast_error&) {
    throw Error(std::string(what) + ": expected a sequence of numbers, got " + typeName(o));
  }
}

/// The SHA-256 of a file (io::fileSha256), read once per process while its size and
/// modification time stay the same (the unpickling cache's rule): trajectory() records the
/// scene's files for every plan of a task file, and its mesh is the same file each time. Throws
/// cannula::Error naming the file when it cannot be read.
std::string fileDigest(const std::string& path) {
  struct Entry {
    std::uintmax_t size = 0;
    std::filesystem::file_time_type::rep modified = 0;
    std::string sha256;
  };
  static std::mutex mutex;
  static std::map<std::string, Entry> digests;
  std::error_code size_error, time_error;
  const std::uintmax_t size = std::filesystem::file_size(path, size_error);
  const auto modified =
      std::filesystem::last_write_time(path, time_error).time_since_epoch().count();
  if (size_error || time_error) return cannula::io::fileSha256(path);
  {
    const std::lock_guard<std::mutex> lock(mutex);
    const auto it = digests.find(path);
    if (it != digests.end() && it->second.size == size && it->second.modified == modified)
      return it->second.sha256;
  }
  Entry e{size, modified, cannula::io::fileSha256(path)};
  const std::lock_guard<std::mutex> lock(mutex);
  return (digests[path] = std::move(e)).sha256;
}

/// The files a scene was made of, from the spec it holds (nothing is read): its scene file
/// (role "scene", when its source is a file), its robot file (when it names one) and its meshes
/// and octrees (by their entry names), as absolute paths.
std::vector<cannula::io::SceneFile> specFiles(const cannula::environment::Scene& scene) {
  const cannula::io::SceneSpec spec = scene.spec();
  const auto absolute = [](const std::string& p) {
    return std::filesystem::absolute(p).lexically_normal().string();
  };
  std::vector<cannula::io::SceneFile> named;
  std::error_code ec;
  if (std::filesystem::is_regular_file(spec.source, ec))
    named.push_back({"scene", absolute(spec.source)});
  if (!spec.robot_file.empty()) named.push_back({"robot", absolute(spec.robot_file)});
  for (const cannula::io::SceneEntry& e : spec.environment)
    if (!e.file.empty()) named.push_back({e.name, absolute(e.file)});
  return named;
}

/// Throws cannula::Error, as the command line does, when writing `path` (the argument `what`)
/// would overwrite one of the files `scene` was made of (specFiles: the scene file is not read
/// again, it may have changed since); nothing is written then.
void requireNotAnInput(const std::string& path, const std::string& what,
                       const cannula::environment::Scene& scene) {
  std::vector<cannula::io::NamedPath> inputs;
  for (const cannula::io::SceneFile& f : specFiles(scene))
    inputs.push_back(
        {f.path, f.role == "scene" ? "the scene file" : "the scene's " + f.role + " file"});
  cannula::io::requireDistinctFiles({{path, what}}, inputs);
}

/// Throws cannula::Error when `path` is the trajectory's scene file or a file its record names
/// (the files it was planned from), as requireNotAnInput.
void requireNotATrajectoryInput(const cp::Trajectory& t, const std::string& path) {
  std::vector<cannula::io::NamedPath> inputs;
  if (!t.scene.empty()) inputs.push_back({t.scene, "the trajectory's scene file"});
  if (t.record)
    for (const cannula::io::FileDigest& f : t.record->files)
      inputs.push_back({f.path, "the trajectory's " + f.role + " file"});
  cannula::io::requireDistinctFiles({{path, "path"}}, inputs);
}

/// The files of a scene, as `cannula plan` records them: a scene read from a file (its source
/// names one) the file and every file it names, as io::sceneFiles reads them from it; a scene
/// made from text (such as airway_scene's), specFiles; each with its SHA-256. Informative: a
/// file that cannot be read is left out (a scene file that cannot be read, the list empty).
std::vector<cannula::io::FileDigest> sceneDigests(const cannula::environment::Scene& scene) {
  std::vector<cannula::io::FileDigest> files;
  try {
    const cannula::io::SceneSpec spec = scene.spec();
    std::error_code ec;
    const std::vector<cannula::io::SceneFile> named =
        std::filesystem::is_regular_file(spec.source, ec) ? cannula::io::sceneFiles(spec.source)
                                                          : specFiles(scene);
    // A file that cannot be read here (a worker without the client's path) is left out alone.
    for (const cannula::io::SceneFile& f : named) {
      try {
        files.push_back({f.role, f.path, fileDigest(f.path)});
      } catch (const Error&) {
      }
    }
  } catch (const Error&) {
    files.clear();
  }
  return files;
}

PyTrajectory trajectoryOf(const PyPlan& p, const cp::JointLimits& limits, double backbone_spacing) {
  if (p.result.status != cp::PlanStatus::Solved) {
    throw Error(std::string("trajectory: the plan is not solved (status ") +
                cp::toString(p.result.status) + "): there is no path to time");
  }
  cp::TrajectoryOptions o;
  o.world_from_base = p.scene->worldFromBase();
  o.backbone_spacing = backbone_spacing;
  PyTrajectory out{cp::timeParametrize(p.scene->robot(), p.result.check, p.result.path, limits, o)};
  out.t.length_unit = p.scene->lengthUnit();
  out.t.planner = p.result.planner;
  out.t.record = p.record;
  if (out.t.record) {
    // The files, as `cannula plan` records them (sceneDigests).
    out.t.record->files = sceneDigests(*p.scene);
    std::error_code ec;
    if (std::filesystem::is_regular_file(p.scene->spec().source, ec))
      out.t.scene = p.scene->spec().source;
  }
  return out;
}

cp::JointLimits jointLimits(double speed, double acceleration, double rotation_speed,
                            double rotation_acceleration) {
  cp::JointLimits l;
  l.translation_speed = speed;
  l.translation_acceleration = acceleration;
  l.rotation_speed = rotation_speed;
  l.rotation_acceleration = rotation_acceleration;
  cp::requireValid(l);
  return l;
}

cp::ValidityOptions validity(double clearance, double min_margin) {
  cp::ValidityOptions v;
  v.clearance = clearance;
  v.min_margin = min_margin;
  return v;
}

/// The deterministic mode's counts by their Python names (the library's checks name the request
/// fields max_iterations and goal_attempts).
void requireIterations(int iterations, int goal_attempts) {
  if (iterations < 0)
    throw Error("iterations: expected 0 (timed) or a positive count, got " +
                std::to_string(iterations));
  if (goal_attempts < 1)
    throw Error("goal_attempts: expected at least 1, got " + std::to_string(goal_attempts));
}

/// The wall-clock budget of a plan from Python (s): `time` when given; else, in the
/// deterministic mode (iterations > 0), the command line's safety net of an hour, so that the
/// iterations and not the clock end the query; else `timed` (the call's usual default).
double planBudget(const std::optional<double>& time, int iterations, double timed) {
  if (time) return *time;
  return iterations > 0 ? 3600.0 : timed;
}

/// The options of run_tasks (and check_task_options): `cannula tasks`' request per task, its
/// budget planBudget(time, iterations, 5 s).
cp::TaskRunOptions taskRunOptions(const std::optional<double>& time, std::uint64_t seed, int jobs,
                                  const std::string& planner, double tolerance, double clearance,
                                  double min_margin, int iterations, int goal_attempts) {
  requireIterations(iterations, goal_attempts);
  cp::TaskRunOptions o;
  o.request_template.time = planBudget(time, iterations, 5.0);
  o.request_template.max_iterations = iterations;
  o.request_template.goal_attempts = goal_attempts;
  o.request_template.seed = seed;
  o.request_template.planner = planner;
  o.request_template.target.tolerance = tolerance;
  o.request_template.validity = validity(clearance, min_margin);
  o.jobs = jobs;
  return o;
}

py::dict planTimes(const cp::PlanResult& r) {
  py::dict d;
  d["goal"] = r.goal_time;
  d["planning"] = r.planning_time;
  d["simplify"] = r.simplify_time;
  d["validation"] = r.validation_time;
  d["total"] = r.total_time;
  return d;
}

Eigen::MatrixXd pathMatrix(const std::vector<ck::Configuration>& path, bool rotation) {
  const int n = path.empty() ? 0 : path.front().translation.size();
  Eigen::MatrixXd m(static_cast<Eigen::Index>(path.size()), n);
  for (std::size_t k = 0; k < path.size(); ++k)
    m.row(static_cast<Eigen::Index>(k)) =
        vec(rotation ? path[k].rotation : path[k].translation).transpose();
  return m;
}

// --- calibration -----------------------------------------------------------------------------

namespace cal = cannula::calibration;

py::dict shapeFitDict(const cal::ShapeFitResult& r) {
  py::dict d;
  d["status"] = cal::toString(r.status);
  d["message"] = r.message;
  d["model"] = ck::toString(r.model);
  d["parameter_names"] = r.parameter_names;
  d["start_parameters"] = r.start_parameters;
  d["fitted_parameters"] = r.fitted_parameters;
  d["standard_errors"] = r.standard_errors;
  d["ci95"] = r.ci95;
  // The transmission model holds B = k1/k2 fixed at its nominal value (B_fixed, as the command
  // line's JSON names it); the torsionless model fits B (fitted_parameters).
  if (r.model != ck::TorsionModel::Rigid) d["B_fixed"] = r.B;
  d["start_frame_position"] = Eigen::Vector3d(r.start_frame.position);
  d["start_frame_rotation"] = Eigen::Vector3d(r.start_frame.rotation);
  d["fitted_frame_position"] = Eigen::Vector3d(r.fitted_frame.position);
  d["fitted_frame_rotation"] = Eigen::Vector3d(r.fitted_frame.rotation);
  d["frame_position_standard_errors"] = Eigen::Vector3d(r.frame_standard_errors.position);
  d["frame_rotation_standard_errors"] = Eigen::Vector3d(r.frame_standard_errors.rotation);
  d["frame_position_ci95"] =
      py::make_tuple(Eigen::Vector3d(r.position_ci95[0]), Eigen::Vector3d(r.position_ci95[1]));
  d["frame_rotation_ci95"] =
      py::make_tuple(Eigen::Vector3d(r.rotation_ci95[0]), Eigen::Vector3d(r.rotation_ci95[1]));
  d["sum_of_distances_before"] = r.sum_before;
  d["sum_of_distances_after"] = r.sum_after;
  d["rotation_at_bound"] = r.rotation_at_bound;
  d["parameters_at_bound"] = r.parameters_at_bound;
  d["mean_tip_error_before"] = r.mean_tip_error_before;
  d["max_tip_error_before"] = r.max_tip_error_before;
  d["mean_tip_error_after"] = r.mean_tip_error_after;
  d["max_tip_error_after"] = r.max_tip_error_after;
  d["errors_after"] = r.errors_after;
  d["residual_sd"] = r.residual_sd;
  d["degrees_of_freedom"] = r.degrees_of_freedom;
  d["intervals_valid"] = r.intervals_valid;
  d["iterations"] = r.iterations;
  return d;
}

// --- plausibility warnings --------------------------------------------------------------------

/// cannula.PlausibilityWarning: the category of the warnings `cannula` on the command line prints
/// as "cannula: warning: ..." (environment/plausibility.hpp, the calibration fits' warnings).
PyObject* plausibility_warning = nullptr;

/// Each message as a PlausibilityWarning attributed to the caller of the package's function (the
/// package wraps every extension function once, hence stack level 2). The GIL must be held. A
/// filter that turns warnings into errors raises.
void warnPlausibility(const std::vector<std::string>& messages) {
  for (const std::string& message : messages) {
    if (PyErr_WarnEx(plausibility_warning, message.c_str(), 2) < 0) throw py::error_already_set();
  }
}

/// environment::sceneWarnings of `scene` in its own length unit, warned.
void warnScene(const ce::Scene& scene) {
  const cannula::io::LengthUnit unit =
      cannula::io::LengthUnit::of(scene.lengthUnit(), "length_unit");
  warnPlausibility(ce::sceneWarnings(scene, unit.name, unit.metres));
}

}  // namespace

PYBIND11_MODULE(_cannula, m) {
  m.doc() = "cannula: concentric-tube robot kinematics, planning and validation (SI units).";
  py::register_exception<Error>(m, "Error", PyExc_ValueError);
  plausibility_warning = PyErr_NewExceptionWithDoc(
      "cannula.PlausibilityWarning",
      "Warned for a value a file or an argument may hold but that makes no physical sense, most "
      "often a unit slip (a modulus in GPa as Pa, a mesh in mm declared in m, an overlap in m "
      "under overlap_mm) or an outlier among measurements; the value is used as given.",
      PyExc_UserWarning, nullptr);
  if (plausibility_warning == nullptr) throw py::error_already_set();
  m.attr("PlausibilityWarning") = py::handle(plausibility_warning);

  // --- Robot -----------------------------------------------------------------------------
  py::class_<ck::RobotModel, RobotPtr>(m, "Robot", R"doc(
A concentric-tube robot (immutable; share it between threads freely). Load one with
load_robot(path). Tubes are outermost first. Configurations are per-tube translations p (m:
the position of the tube's proximal end along the base axis, -length <= p <= 0) and rotations
alpha (rad) at the base; positions and rotations returned are in the robot's base frame.
Pickles (and copies) exactly: the copy is made from the same description, every number bit for
bit, and needs no robot file.)doc")
      .def_property_readonly("name", &ck::RobotModel::name, "the robot file's name")
      .def_property_readonly("tube_count", &ck::RobotModel::tubeCount, "number of tubes")
      .def_property_readonly(
          "tube_names",
          [](const ck::RobotModel& r) {
            std::vector<std::string> names;
            for (const ck::Tube& t : r.tubes()) names.push_back(t.spec.name);
            return names;
          },
          "tube names, outermost first")
      .def_property_readonly(
          "tube_lengths",
          [](const ck::RobotModel& r) {
            Eigen::VectorXd l(r.tubeCount());
            for (int i = 0; i < r.tubeCount(); ++i) l[i] = r.tube(i).length;
            return l;
          },
          "total arc length of each tube (m), outermost first")
      .def_property_readonly(
          "torsion", [](const ck::RobotModel& r) { return ck::toString(r.torsion()); },
          "the torsion model: 'transmission', 'rigid' or 'cosserat'")
      .def(
          "check_limits",
          [](const ck::RobotModel& r, const Eigen::VectorXd& t, const Eigen::VectorXd& a) {
            const ck::LimitCheck c = r.checkLimits(configuration(r, t, a));
            return py::make_tuple(c.ok, c.message);
          },
          py::arg("translation"), py::arg("rotation"),
          "(ok, message): whether the configuration (m, rad) satisfies the joint limits, and which "
          "limit it breaks")
      .def(
          "mid_configuration",
          [](const ck::RobotModel& r) {
            const ck::Configuration q = r.midConfiguration();
            return py::make_tuple(vec(q.translation), vec(q.rotation));
          },
          "(translation, rotation) of the middle of the joint space (m, rad)")
      .def(
          "retracted_configuration",
          [](const ck::RobotModel& r) {
            const ck::Configuration q = cp::retractedConfiguration(r);
            return py::make_tuple(vec(q.translation), vec(q.rotation));
          },
          "(translation, rotation) with every distal end at the base (m, rad): the planner's "
          "default start")
      .def(
          "forward_kinematics",
          [](const RobotPtr& r, const Eigen::VectorXd& t, const Eigen::VectorXd& a,
             const std::optional<Eigen::VectorXd>& psi0) {
            return forwardKinematics(r, t, a, psi0);
          },
          py::arg("translation"), py::arg("rotation"), py::arg("psi0") = py::none(), R"doc(
Forward kinematics at translation (n,) m and rotation (n,) rad: the equilibrium reached by
descent from psi0 (rad; default the untwisted guess psi = rotation), as C++
kinematics::forwardKinematics. Returns a ForwardKinematics (status, tip_position (3,) m,
tip_rotation (3, 3), psi (n,) rad, stability_margin, backbone(spacing)). A configuration outside
the joint limits gives status "outside_joint_limits" (and NaN tip, psi and margin: nothing was
computed), not an exception; wrong sizes or NaN raise
cannula.Error. `cannula fk` on the command line turns the robot from rest instead (the state a
robot reaches by turning continuously from zero rotation): turn_from_rest() gives that state's
psi, to pass as psi0.)doc")
      .def(
          "forward_kinematics_batch",
          [](const RobotPtr& r,
             const py::array_t<double, py::array::c_style | py::array::forcecast>& t,
             const py::array_t<double, py::array::c_style | py::array::forcecast>& a,
             bool tip_rotations) { return forwardKinematicsBatch(r, t, a, tip_rotations); },
          py::arg("translations"), py::arg("rotations"), py::arg("tip_rotations") = false, R"doc(
forward_kinematics for each row of translations (N, n) m and rotations (N, n) rad, each from the
untwisted guess, in C++ with the GIL released. Returns a dict of arrays: tip_positions (N, 3) m,
tip_rotations (N, 3, 3) (only with tip_rotations=True), psi (N, n) rad, stability_margin (N,), status (N,) strings ("ok",
"outside_joint_limits", "not_converged"), ok (N,) booleans. A row outside the joint limits (or
with a NaN) gives status "outside_joint_limits" and NaN values: nothing was computed for it.)doc")
      .def(
          "tip_jacobian",
          [](const RobotPtr& r, const Eigen::VectorXd& t, const Eigen::VectorXd& a,
             const std::optional<Eigen::VectorXd>& psi0, const std::string& frame) {
            if (frame != "base" && frame != "tip")
              throw Error("frame: expected 'base' or 'tip', got '" + frame + "'");
            PyFk f = forwardKinematics(r, t, a, psi0);
            if (f.fk.status != ck::FkStatus::Ok)
              throw Error("translation, rotation: no equilibrium to differentiate (" +
                          std::string(ck::toString(f.fk.status)) + ": " + f.fk.message + ")");
            ck::Jacobian J;
            if (!ck::tipJacobian(*r, *f.data, frame == "base" ? ck::Frame::Base : ck::Frame::Tip,
                                 J))
              throw Error(
                  "translation, rotation: the equilibrium is singular (margin 0): no "
                  "Jacobian");
            return Eigen::MatrixXd(J);
          },
          py::arg("translation"), py::arg("rotation"), py::arg("psi0") = py::none(),
          py::arg("frame") = "base", R"doc(
The analytic tip Jacobian (6, 2n) at the equilibrium forward_kinematics finds: rows linear
velocity (m per unit joint rate) then angular velocity (rad), in the base frame ("base") or the
tip frame ("tip"); columns in joint order p_0, alpha_0, p_1, alpha_1, ... (m, rad).)doc")
      .def(
          "turn_from_rest",
          [](const RobotPtr& r, const Eigen::VectorXd& t, const Eigen::VectorXd& a) {
            const ck::Configuration q = configuration(*r, t, a);
            ck::PathResult p;
            {
              py::gil_scoped_release release;
              p = ck::turnFromRest(*r, q);
            }
            return pathResultDict(p);
          },
          py::arg("translation"), py::arg("rotation"), R"doc(
The state reached by turning the robot from rest (every rotation 0, untwisted) to the given
rotations at fixed translation, followed by continuation, as `cannula fk` and `cannula check` do.
Returns a dict: status, message, snapped, snaps (list of dicts: t, translation, rotation,
psi_before, psi_after, margin_before), t, psi, stability_margin (per sample), final_psi (n,) rad.)doc")
      .def(
          "follow_path",
          [](const RobotPtr& r, const std::pair<Eigen::VectorXd, Eigen::VectorXd>& start,
             const std::pair<Eigen::VectorXd, Eigen::VectorXd>& end,
             const std::optional<Eigen::VectorXd>& psi0, int samples) {
            const ck::Configuration q0 =
                configuration(*r, start.first, start.second, "start translation", "start rotation");
            const ck::Configuration q1 =
                configuration(*r, end.first, end.second, "end translation", "end rotation");
            std::optional<ck::TubeVector> p0;
            if (psi0) p0 = tubeVector(*psi0, r->tubeCount(), "psi0");
            ck::PathFollowOptions o;
            o.samples = samples;
            ck::PathResult p;
            {
              py::gil_scoped_release release;
              p = ck::followPath(*r, q0, p0, q1, o);
            }
            return pathResultDict(p);
          },
          py::arg("start"), py::arg("end"), py::arg("psi0") = py::none(), py::arg("samples") = 100,
          R"doc(
Follows the stable equilibrium along the straight joint motion from start to end (each a
(translation, rotation) pair, m and rad) by continuation, from the minimum reached from psi0 at
start (default the untwisted guess), and reports every snap (the followed minimum vanishing).
Returns the dict of turn_from_rest; samples + 1 equally spaced points are reported (t = 0,
1/samples, ..., 1).)doc")
      .def(py::pickle([](const ck::RobotModel& r) { return robotState(r); },
                      [](const py::tuple& state) {
                        return std::make_shared<ck::RobotModel>(robotSpecOfState(state));
                      }))
      .def("_fk_loop_seconds", &fkLoopSeconds, py::arg("translations"), py::arg("rotations"),
           "benchmark helper: seconds the C++ loop of forward_kinematics_batch spends on these "
           "configurations (no numpy conversion)");

  m.def(
      "load_robot",
      [](const std::filesystem::path& path_file) -> RobotPtr {
        const std::string path = path_file.string();
        auto robot = std::make_shared<ck::RobotModel>(cannula::io::loadRobot(path));
        const cannula::io::LengthUnit unit =
            cannula::io::LengthUnit::of(cannula::io::lengthUnitOf(path), path + ": length_unit");
        warnPlausibility(ce::robotWarnings(*robot, unit.name, unit.metres, path));
        return robot;
      },
      py::arg("path"),
      "Reads a robot file (YAML; its lengths in its length_unit, converted to SI). Raises "
      "cannula.Error naming the file, the key and the problem. Implausible values (a modulus "
      "below 1 GPa, a bending strain above 10 %, as `cannula` warns of) are warned as "
      "cannula.PlausibilityWarning.");

  py::class_<PyFk>(m, "ForwardKinematics",
                   "The result of Robot.forward_kinematics (SI, base frame).")
      .def_property_readonly(
          "status", [](const PyFk& f) { return ck::toString(f.fk.status); },
          "'ok', 'outside_joint_limits' or 'not_converged'")
      .def_property_readonly(
          "message", [](const PyFk& f) { return f.fk.message; },
          "why the status is not 'ok' (empty when it is)")
      .def_property_readonly(
          "ok", [](const PyFk& f) { return f.fk.status == ck::FkStatus::Ok; }, "status == 'ok'")
      .def_property_readonly(
          "tip_position", [](const PyFk& f) { return Eigen::Vector3d(f.fk.tip.translation()); },
          "tip position (3,) m, base frame (NaN outside the joint limits)")
      .def_property_readonly(
          "tip_rotation", [](const PyFk& f) { return Eigen::Matrix3d(f.fk.tip.linear()); },
          "tip frame's rotation (3, 3), base frame; its z axis is the tip tangent")
      .def_property_readonly(
          "tip_pose", [](const PyFk& f) { return Eigen::Matrix4d(f.fk.tip.matrix()); },
          "tip pose (4, 4), base frame, translation in m")
      .def_property_readonly(
          "psi", [](const PyFk& f) { return vec(f.fk.psi); },
          "equilibrium angle of each tube past its transmission (n,) rad (docs/model.md section 3; "
          "alpha for the rigid model)")
      .def_property_readonly(
          "stability_margin", [](const PyFk& f) { return f.fk.stability_margin; },
          "stability margin of the equilibrium (> 0 stable; 1 for the rigid model)")
      .def_property_readonly(
          "stable", [](const PyFk& f) { return f.fk.stable; }, "stability_margin > 0")
      .def_property_readonly(
          "iterations", [](const PyFk& f) { return f.fk.iterations; },
          "Newton iterations of the equilibrium solve (0 for the rigid model)")
      .def_property_readonly(
          "translation", [](const PyFk& f) { return vec(f.q.translation); },
          "the configuration's translations (n,) m")
      .def_property_readonly(
          "rotation", [](const PyFk& f) { return vec(f.q.rotation); },
          "the configuration's rotations (n,) rad")
      .def(
          "integration_error",
          [](const PyFk& f) {
            if (f.fk.status != ck::FkStatus::Ok)
              throw Error("integration_error: the result is " +
                          std::string(ck::toString(f.fk.status)) + " (no solution to estimate)");
            py::gil_scoped_release release;
            return ck::cosseratErrorEstimate(*f.robot, f.q, f.fk.psi);
          },
          R"doc(
An estimate of the integration error of the tip position (m) under the Cosserat model: the
difference between the solution at the model's resolution and at twice it, times 16/15
(Richardson extrapolation of RK4), as `cannula fk --json` reports it (integration_error, there in
the robot file's unit). 0 for the closed-form models (transmission, rigid). Costs two more
solves at the finer resolution (the GIL is released). Raises cannula.Error unless the status is
"ok".)doc")
      .def(
          "backbone",
          [](const PyFk& f, double spacing, bool arc_length) -> py::object {
            if (f.fk.status == ck::FkStatus::OutsideJointLimits)
              throw Error("backbone: the configuration is outside the joint limits (no shape)");
            requirePositiveLength(spacing, "spacing");
            const double count = ck::backboneSampleCount(*f.robot, *f.data, spacing);
            if (!(count <= ck::kMaxBackboneSamples))
              throw Error("spacing: " + cannula::numberText(spacing) +
                          " m gives more than 1e6 backbone "
                          "points; expected a coarser spacing");
            const std::vector<ck::BackbonePoint> pts =
                ck::sampleBackbone(*f.robot, *f.data, spacing);
            Eigen::MatrixXd xyz(static_cast<Eigen::Index>(pts.size()), 3);
            Eigen::VectorXd s(static_cast<Eigen::Index>(pts.size()));
            for (std::size_t k = 0; k < pts.size(); ++k) {
              xyz.row(static_cast<Eigen::Index>(k)) = pts[k].frame.translation().transpose();
              s[static_cast<Eigen::Index>(k)] = pts[k].s;
            }
            if (arc_length) return py::make_tuple(xyz, s);
            return py::cast(xyz);
          },
          py::arg("spacing") = 1e-3, py::arg("arc_length") = false,
          "Backbone points (M, 3) in the base frame (m) from the base to the tip, at most "
          "`spacing` "
          "m apart; with arc_length=True also their arc lengths (M,) m from the base.");

  // --- IK --------------------------------------------------------------------------------
  struct PyIk {
    RobotPtr robot;
    std::shared_ptr<const ck::IkSolver> solver;
    double direction_band = 0.0;  // rad: IkTarget::angular_tolerance of a target's direction
  };
  py::class_<PyIk>(m, "IkSolver", R"doc(
Damped least-squares inverse kinematics with random restarts and a table of start
configurations (C++ kinematics::IkSolver). Targets are tip positions in the robot's base frame
(m). IkSolver(robot, tolerance=1e-6 m, time_budget=5e-3 s, seed=1, max_restarts=1000,
direction_tolerance=1e-4 rad, min_margin=0). direction_tolerance (rad, in (0, pi]) is how far
the tip tangent may be off a solve's direction: within it the position is brought to the
tolerance (as `cannula ik --direction-tolerance-deg`). A restart budget (max_restarts) instead of the
wall-clock budget makes the result independent of the machine's speed: pass
time_budget=float('inf'). The at most max_restarts + 1 starts are taken nearest first: the seed
and the 8 start-table entries whose tips lie nearest the target, by that distance, then random
ones (so with max_restarts < 8 the seed is tried only when it ranks among them); a result's
`restarts` counts the starts other than the seed.)doc")
      .def(py::init([](const RobotPtr& robot, double tolerance, double time_budget,
                       std::uint64_t seed, int max_restarts, double direction_tolerance,
                       double min_margin) {
             ck::IkOptions o;
             o.position_tolerance = tolerance;
             o.time_budget = time_budget;
             o.seed = seed;
             o.max_restarts = max_restarts;
             o.min_margin = min_margin;
             if (!(tolerance > 0) || !std::isfinite(tolerance))
               throw Error("tolerance: expected a positive length (m)");
             if (!(time_budget > 0)) throw Error("time_budget: expected a positive time (s)");
             if (max_restarts < 0) throw Error("max_restarts: expected a count >= 0");
             // As cannula ik: the solver's threshold and each target's dead band.
             const double band =
                 ck::applyDirectionTolerance(o, direction_tolerance, "direction_tolerance");
             if (!(min_margin >= 0.0 && min_margin <= 1.0))
               throw Error("min_margin: expected a stability margin in [0, 1]");
             return PyIk{robot, std::make_shared<const ck::IkSolver>(*robot, o), band};
           }),
           py::arg("robot"), py::arg("tolerance") = 1e-6, py::arg("time_budget") = 5e-3,
           py::arg("seed") = 1, py::arg("max_restarts") = 1000,
           py::arg("direction_tolerance") = 1e-4, py::arg("min_margin") = 0.0)
      .def(
          "solve",
          [](const PyIk& s, const Eigen::VectorXd& target,
             const std::optional<Eigen::VectorXd>& direction,
             const std::optional<Eigen::VectorXd>& seed_translation,
             const std::optional<Eigen::VectorXd>& seed_rotation) {
            ck::IkTarget tg;
            tg.position = point3(target, "target");
            if (direction) {
              const Eigen::Vector3d d = point3(*direction, "direction");
              if (!(d.norm() > 0)) throw Error("direction: expected a non-zero vector");
              tg.direction = d.normalized();
              tg.angular_tolerance = s.direction_band;
            }
            if (seed_translation.has_value() != seed_rotation.has_value())
              throw Error("seed_translation, seed_rotation: expected both or neither");
            ck::Configuration seed = s.robot->midConfiguration();
            if (seed_translation)
              seed = configuration(*s.robot, *seed_translation, *seed_rotation, "seed_translation",
                                   "seed_rotation");
            if (const ck::LimitCheck c = s.robot->checkLimits(seed); !c.ok)
              throw Error("seed_translation, seed_rotation: the seed breaks a joint limit: " +
                          c.message);
            ck::IkResult r;
            {
              py::gil_scoped_release release;
              const ck::PathResult rest = ck::turnFromRest(*s.robot, seed);
              if (rest.status != ck::PathStatus::Completed)
                throw Error(
                    "seed_translation, seed_rotation: the seed's state cannot be followed "
                    "from rest: " +
                    rest.message);
              r = s.solver->solve(tg, seed, rest.final_psi);
            }
            py::dict d;
            d["status"] = ck::toString(r.status);
            d["converged"] = r.status == ck::IkStatus::Converged;
            d["message"] = r.message;
            d["translation"] = vec(r.q.translation);
            d["rotation"] = vec(r.q.rotation);
            d["psi"] = vec(r.psi);
            d["tip_position"] = Eigen::Vector3d(r.tip.translation());
            d["tip_rotation"] = Eigen::Matrix3d(r.tip.linear());
            d["position_error"] = r.position_error;
            d["direction_error"] = direction ? py::cast(r.direction_error) : py::none();
            d["iterations"] = r.iterations;
            d["restarts"] = r.restarts;
            d["time"] = r.time;
            return py::module_::import("types").attr("SimpleNamespace")(**d);
          },
          py::arg("target"), py::arg("direction") = py::none(),
          py::arg("seed_translation") = py::none(), py::arg("seed_rotation") = py::none(), R"doc(
Solves for a tip at `target` (3,) m in the base frame (and, optionally, a tip direction (3,)),
from the seed (default the middle of the joint space) in its state turned from rest, as
`cannula ik` does. Returns an object with status ("converged", "not_converged",
"invalid_input"), converged, message, translation (n,) m, rotation (n,) rad, psi, tip_position,
tip_rotation, position_error (m), direction_error (rad; None without a direction), iterations, restarts, time (s). An
unreachable target is status "not_converged" with the closest configuration found.)doc");

  // --- Scene -----------------------------------------------------------------------------
  py::class_<ce::Scene, ScenePtr>(m, "Scene", R"doc(
A robot at a base pose among walls and obstacles (immutable; share it between threads). Lengths
are SI inside (m); length_unit is the file's display unit. The world frame is the frame of the
meshes; world_from_base is the robot base's pose in it (4, 4).

Pickles (for Dask and multiprocessing) by reference to its files: the state holds the robot
(exactly, as Robot's), the base pose and the environment's entries with their files as absolute
paths, not the meshes themselves, so the process that unpickles it must see those files at the
same paths (a shared file system), and reads them again. A process keeps the walls of the last 4
environments it unpickled (keyed by the entries and the files' sizes and modification times), so
many tasks sent with the same scene read its mesh once per process.)doc")
      .def_property_readonly(
          "robot",
          [](const ce::Scene& s) { return std::const_pointer_cast<ck::RobotModel>(s.robotPtr()); },
          "the scene's Robot")
      .def_property_readonly(
          "length_unit", &ce::Scene::lengthUnit,
          "the scene file's display unit ('mm', 'm', ...); values in Python are SI")
      .def(py::pickle([](const ce::Scene& scene) { return sceneState(scene); },
                      [](const py::tuple& state) { return sceneOfState(state); }))
      .def_property_readonly("has_lumen", &ce::Scene::hasLumen,
                             "whether the scene has a lumen (an airway the robot must stay inside)")
      .def_property_readonly(
          "world_from_base",
          [](const ce::Scene& s) { return Eigen::Matrix4d(s.worldFromBase().matrix()); },
          "the robot base's pose in the world frame (4, 4), translation in m")
      .def(
          "with_base",
          [](const ce::Scene& s, const Eigen::Matrix4d& pose) {
            return std::make_shared<ce::Scene>(s.withBase(isometry(pose, "world_from_base")));
          },
          py::arg("world_from_base"),
          "The same scene (walls shared, not reloaded) with the robot's base at the rigid pose "
          "world_from_base (4, 4), m.")
      .def(
          "check",
          [](const ce::Scene& s, const Eigen::VectorXd& t, const Eigen::VectorXd& a,
             double capsule_length, double clearance, double min_margin) {
            const ck::RobotModel& model = s.robot();
            const ck::Configuration q = configuration(model, t, a);
            if (!(capsule_length > 0) || !std::isfinite(capsule_length))
              throw Error("capsule_length: expected a positive length (m)");
            const cp::ValidityOptions v = [&] {
              cp::ValidityOptions o = validity(clearance, min_margin);
              o.max_capsule_length = capsule_length;
              cp::requireValid(o);
              return o;
            }();
            // Every field is there whatever the status: None (False for valid) where the state
            // was not reached.
            py::dict d;
            for (const char* key : {"psi", "snapped", "in_collision", "base_inside", "clearance",
                                    "closest_arc_length", "contacts", "capsule_error",
                                    "stability_margin", "collision_free"})
              d[key] = py::none();
            d["valid"] = false;
            if (const ck::LimitCheck c = model.checkLimits(q); !c.ok) {
              d["status"] = "outside_joint_limits";
              d["message"] = c.message;
              d["state_status"] = "outside_joint_limits";
              return py::module_::import("types").attr("SimpleNamespace")(**d);
            }
            ck::FkResult fk;
            ce::SceneCheck c;
            cp::StateCheck state;
            double margin = 0.0;
            bool snapped = false;
            {
              py::gil_scoped_release release;
              ck::KinematicsData data(model);
              fk = ck::forwardKinematicsFromRest(model, data, q, &snapped);
              if (fk.status == ck::FkStatus::Ok) {
                if (!(ce::capsuleCount(model, data, capsule_length) <= ce::kMaxCapsules))
                  throw Error("capsule_length: too short: more than 1e5 capsules");
                ce::SceneChecker checker(s, capsule_length);
                c = checker.check(data);
                cp::MotionChecker states(s, v);
                state = states.checkState(q, true);
                // The margin judged (the checker's canonical state, when it got that far), as
                // `cannula check` reports it; else this state's.
                margin = state.hasCanonicalState() ? state.state.stability_margin
                                                   : ck::stabilityMargin(model, data, fk.psi);
              }
            }
            if (fk.status != ck::FkStatus::Ok) {
              d["status"] = "not_converged";
              d["message"] = fk.message;
              d["state_status"] = "not_converged";
              return py::module_::import("types").attr("SimpleNamespace")(**d);
            }
            d["status"] = "ok";
            d["message"] = state.message;
            d["psi"] = vec(fk.psi);
            d["snapped"] = snapped;
            d["in_collision"] = c.contact.in_collision;
            d["base_inside"] = c.base_inside;
            d["valid"] = state.valid();
            d["state_status"] = cp::toString(state.status);
            d["collision_free"] = c.valid();
            d["stability_margin"] = margin;
            d["clearance"] = c.contact.clearance;
            d["closest_arc_length"] = c.contact.closest_capsule >= 0
                                          ? py::cast(c.contact.closest_arc_length)
                                          : py::none();
            py::list contacts;
            for (const ce::CapsuleContact& k : c.contact.contacts) {
              py::dict e;
              e["capsule"] = k.capsule;
              e["arc_length"] = k.arc_length;
              e["point"] = Eigen::Vector3d(k.point);
              contacts.append(e);
            }
            d["contacts"] = contacts;
            d["capsule_error"] = c.capsule_error;
            return py::module_::import("types").attr("SimpleNamespace")(**d);
          },
          py::arg("translation"), py::arg("rotation"), py::arg("capsule_length") = 2e-3,
          py::arg("clearance") = 0.2e-3, py::arg("min_margin") = 0.05, R"doc(
The robot turned from rest to translation (n,) m, rotation (n,) rad, checked against the scene as
`cannula check` does, its backbone swept as capsules of at most capsule_length (m). Returns an
object with status ("ok", "outside_joint_limits", "not_converged"), message (why the state is
invalid, "" when valid), valid (as plan judges a state: no snap from rest, stability margin at
least min_margin, clearance (m) above `clearance`, base inside the lumen; plan's defaults),
state_status ("valid", "too_close", "low_margin", "snaps_from_rest", "in_collision",
"base_outside_lumen", ...), and, when ok (None otherwise): collision_free (no contact and the base
inside: the geometry alone), in_collision, base_inside (True without a lumen), clearance (m; inf
without obstacles, 0 in collision), closest_arc_length (m from the base, None without obstacles),
contacts (capsule, arc_length m, point (3,) world frame m), psi, snapped, stability_margin,
capsule_error (m).)doc");

  m.def(
      "load_scene",
      [](const std::filesystem::path& path_file) {
        const std::string path = path_file.string();
        ScenePtr scene;
        {
          py::gil_scoped_release release;  // meshes may take seconds to read
          scene = std::make_shared<ce::Scene>(ce::Scene::load(path));
        }
        warnScene(*scene);
        return scene;
      },
      py::arg("path"),
      "Reads a scene file (YAML) and everything it names (robot, meshes, octrees), GIL released. "
      "Raises cannula.Error naming the file, the entry and the problem. Implausible values (the "
      "robot's, or a lumen mesh out of scale with the robot, as `cannula` warns of) are warned as "
      "cannula.PlausibilityWarning.");
  m.def(
      "parse_scene",
      [](const std::string& text, const std::string& source) {
        ScenePtr scene;
        {
          py::gil_scoped_release release;
          scene = std::make_shared<ce::Scene>(ce::Scene(cannula::io::parseSceneSpec(text, source)));
        }
        warnScene(*scene);
        return scene;
      },
      py::arg("text"), py::arg("source") = "<scene>",
      "A scene from YAML text (the scene file format); relative paths resolve against the "
      "directory of `source`. Implausible values are warned as load_scene warns of them.");

  // --- planning --------------------------------------------------------------------------
  py::class_<PyTrajectory>(m, "Trajectory", R"doc(
A time-parametrised trajectory (SI: s, m, rad; positions in the scene's world frame), each path
segment executed rest to rest with a synchronised trapezoidal profile. The arrays are per
waypoint. Pickles (and copies) through its JSON document: every number comes back as it was
but the tips' orientations, which the document holds as quaternions (within 1e-15).)doc")
      .def(py::pickle([](const PyTrajectory& t) { return cp::trajectoryJson(t.t); },
                      [](const std::string& text) {
                        return PyTrajectory{cp::parseTrajectoryJson(text, "a pickled Trajectory")};
                      }))
      .def_property_readonly(
          "duration", [](const PyTrajectory& t) { return t.t.duration; },
          "s, the last waypoint's time")
      .def_property_readonly(
          "min_clearance", [](const PyTrajectory& t) { return t.t.min_clearance; },
          "m, the least distance to an obstacle over the waypoints (inf without obstacles)")
      .def_property_readonly(
          "min_margin", [](const PyTrajectory& t) { return t.t.min_margin; },
          "the least stability margin over the waypoints")
      .def_property_readonly(
          "joint_names", [](const PyTrajectory& t) { return t.t.joint_names; },
          "the joints' names, 'outer.translation', 'outer.rotation', ...")
      .def_property_readonly(
          "planner", [](const PyTrajectory& t) { return t.t.planner; },
          "the planner that solved the query (may be empty)")
      .def_property_readonly(
          "robot_name", [](const PyTrajectory& t) { return t.t.robot_name; }, "the robot's name")
      .def_property_readonly(
          "waypoints",
          [](const PyTrajectory& tr) {
            const auto& w = tr.t.waypoints;
            const Eigen::Index W = static_cast<Eigen::Index>(w.size());
            const int n = w.empty() ? 0 : w.front().q.translation.size();
            Eigen::VectorXd time(W), clearance(W), margin(W);
            Eigen::MatrixXd p(W, n), a(W, n), psi(W, n), tip(W, 3);
            std::vector<bool> vertex;
            for (Eigen::Index k = 0; k < W; ++k) {
              const cp::Waypoint& x = w[static_cast<std::size_t>(k)];
              time[k] = x.time;
              clearance[k] = x.clearance;
              margin[k] = x.stability_margin;
              p.row(k) = vec(x.q.translation).transpose();
              a.row(k) = vec(x.q.rotation).transpose();
              psi.row(k) = vec(x.psi).transpose();
              tip.row(k) = x.tip.translation().transpose();
              vertex.push_back(x.vertex);
            }
            py::dict d;
            d["time"] = time;
            d["vertex"] = py::module_::import("numpy").attr("array")(vertex, "bool");
            d["translation"] = p;
            d["rotation"] = a;
            d["psi"] = psi;
            d["tip_position"] = tip;
            d["clearance"] = clearance;
            d["stability_margin"] = margin;
            return d;
          },
          "dict of arrays: time (W,) s, vertex (W,) bool (at rest), translation (W, n) m, rotation "
          "(W, n) rad, psi (W, n) rad, tip_position (W, 3) m world frame, clearance (W,) m, "
          "stability_margin (W,)")
      .def(
          "to_json", [](const PyTrajectory& t) { return cp::trajectoryJson(t.t); },
          "the cannula-trajectory JSON document (version 1)")
      .def(
          "to_csv", [](const PyTrajectory& t) { return cp::trajectoryCsv(t.t); },
          "the trajectory as CSV: one row per waypoint, SI units named in the header (time_s, "
          "the joints in m and rad, the tip in m, clearance_m, stability_margin)")
      .def(
          "write_json",
          [](const PyTrajectory& t, const std::filesystem::path& path_file) {
            const std::string path = path_file.string();
            requireNotATrajectoryInput(t.t, path);
            cp::writeTrajectoryJson(t.t, path);
          },
          py::arg("path"),
          "writes to_json() atomically (the old file is kept on failure); raises cannula.Error, "
          "writing nothing, when `path` is its scene file or a file its record names (as "
          "`cannula plan --out` refuses to overwrite an input)")
      .def(
          "write_csv",
          [](const PyTrajectory& t, const std::filesystem::path& path_file) {
            const std::string path = path_file.string();
            requireNotATrajectoryInput(t.t, path);
            cp::writeTrajectoryCsv(t.t, path);
          },
          py::arg("path"), "writes to_csv() atomically; refuses the paths write_json refuses");
  m.def(
      "read_trajectory",
      [](const std::filesystem::path& path_file) {
        const std::string path = path_file.string();
        return PyTrajectory{cp::readTrajectoryJson(path)};
      },
      py::arg("path"),
      "Reads a cannula-trajectory JSON file (raises cannula.Error when malformed).");

  py::class_<PyPlan>(m, "PlanResult",
                     "The outcome of plan(): status, message, failure, path, times. Pickles "
                     "(every field; the scene by reference to its files, as Scene pickles).")
      .def(py::pickle([](const PyPlan& p) { return planState(p); },
                      [](const py::tuple& state) { return planOfState(state); }))
      .def_property_readonly(
          "status", [](const PyPlan& p) { return cp::toString(p.result.status); },
          "'solved', 'invalid_input', 'start_invalid', 'goal_invalid', 'unreachable', 'no_path', "
          "'validation_failed' or 'interrupted'")
      .def_property_readonly(
          "solved", [](const PyPlan& p) { return p.result.status == cp::PlanStatus::Solved; },
          "status == 'solved'")
      .def_property_readonly(
          "message", [](const PyPlan& p) { return p.result.message; }, "what happened, in words")
      .def_property_readonly(
          "failure",
          [](const PyPlan& p) {
            return jsonToPython(cannula::cli::failureJson(p.result.failure, p.scene->robot()));
          },
          "why an unsolved query failed: the dict `cannula plan --json` prints as `failure` "
          "(reason, explanation, evidence in SI with _m keys)")
      .def_property_readonly(
          "path",
          [](const PyPlan& p) {
            return py::make_tuple(pathMatrix(p.result.path, false),
                                  pathMatrix(p.result.path, true));
          },
          "(translations (K, n) m, rotations (K, n) rad): the path's vertices, start to goal")
      .def_property_readonly(
          "planner", [](const PyPlan& p) { return p.result.planner; },
          "the planner that solved the query")
      .def_property_readonly(
          "times", [](const PyPlan& p) { return planTimes(p.result); },
          "dict of s: goal, planning, simplify, validation, total")
      .def_property_readonly(
          "goal_states", [](const PyPlan& p) { return p.result.goal_states; },
          "goal configurations sampled through the IK")
      .def_property_readonly(
          "path_length", [](const PyPlan& p) { return p.result.path_length; },
          "the path's length in the joint space's metric (m)")
      .def_property_readonly(
          "min_clearance", [](const PyPlan& p) { return p.result.check.min_clearance; },
          "m, the least distance to an obstacle along the validated path (inf without obstacles)")
      .def_property_readonly(
          "min_margin", [](const PyPlan& p) { return p.result.check.min_margin; },
          "the least stability margin along the validated path")
      .def(
          "trajectory",
          [](const PyPlan& p, double speed, double acc, double rspeed, double racc,
             double spacing) {
            return trajectoryOf(p, jointLimits(speed, acc, rspeed, racc), spacing);
          },
          py::arg("max_speed") = 10e-3, py::arg("max_acceleration") = 20e-3,
          py::arg("max_rotation_speed") = 1.5707963267948966,
          py::arg("max_rotation_acceleration") = 3.141592653589793,
          py::arg("backbone_spacing") = 0.0,
          "The solved path timed under the joint limits (m/s, m/s^2, rad/s, rad/s^2; the "
          "defaults of `cannula plan`), with the query's record and the scene's files as they "
          "are now (a scene file and all it names, or a text scene's robot file, meshes and "
          "octrees, with their SHA-256). Raises cannula.Error when the plan is not solved.");

  m.def(
      "plan",
      [](const ScenePtr& scene, const Eigen::VectorXd& target, const std::optional<double>& time,
         std::uint64_t seed, double tolerance, const std::string& planner,
         const std::optional<Eigen::VectorXd>& direction, double angle_tolerance,
         const std::optional<Eigen::VectorXd>& start_translation,
         const std::optional<Eigen::VectorXd>& start_rotation, double clearance, double min_margin,
         bool simplify, int iterations, int goal_attempts) {
        const ck::RobotModel& model = scene->robot();
        requireIterations(iterations, goal_attempts);
        cp::PlanRequest r;
        r.max_iterations = iterations;
        r.goal_attempts = goal_attempts;
        r.target.position = point3(target, "target");
        r.target.tolerance = tolerance;
        if (direction) {
          r.target.direction = point3(*direction, "direction");
          r.target.angular_tolerance = angle_tolerance;
        }
        r.time = planBudget(time, iterations, 1.0);
        r.seed = seed;
        r.planner = planner;
        r.simplify = simplify;
        r.validity = validity(clearance, min_margin);
        ck::Configuration start = cp::retractedConfiguration(model);
        if (start_translation)
          start.translation =
              tubeVector(*start_translation, model.tubeCount(), "start_translation");
        if (start_rotation)
          start.rotation = tubeVector(*start_rotation, model.tubeCount(), "start_rotation");
        r.start = start;
        cp::requirePlannerName(planner);
        cp::requireValid(r, model);
        PyPlan out{scene, {}, std::nullopt};
        const InterruptPoll interrupt;
        r.should_stop = interrupt.poll();
        {
          py::gil_scoped_release release;
          out.result = cp::plan(*scene, r);
        }
        interrupt.rethrow();
        out.record = cp::planRecord(r, out.result);
        return out;
      },
      py::arg("scene"), py::arg("target"), py::arg("time") = py::none(), py::arg("seed") = 1,
      py::arg("tolerance") = 1e-3, py::arg("planner") = "deploy", py::arg("direction") = py::none(),
      py::arg("angle_tolerance") = 0.1, py::arg("start_translation") = py::none(),
      py::arg("start_rotation") = py::none(), py::arg("clearance") = 0.2e-3,
      py::arg("min_margin") = 0.05, py::arg("simplify") = true, py::arg("iterations") = 0,
      py::arg("goal_attempts") = 200, R"doc(
Plans a snap-free, collision-free motion of the scene's robot from the start (default fully
retracted; m, rad) until its tip is within `tolerance` (m) of `target` (3,) (world frame, m), as
`cannula plan` does: `time` s of wall-clock budget for the whole query (default 1; 3600 with
iterations), `seed` for its random
numbers, the planner by name (planner_names()), the validity's clearance (m) and min_margin;
with `direction` (3,) (world frame, any non-zero length) the tip's tangent must also lie within
angle_tolerance (rad, in (0, pi]) of it. iterations > 0 is the deterministic mode of `cannula
plan --iterations` (the same answer on any machine and under any load): the goal search ends
after goal_attempts IK queries, the planner after `iterations` iterations, `time` only a safety
net (an hour unless given). The GIL is released while it plans. Expected outcomes (unreachable
target, no path in time, invalid start) are statuses of the PlanResult, with `failure` saying
why; invalid arguments raise cannula.Error.)doc");
  m.def("planner_names", &cp::plannerNames, "the planners plan() accepts");

  m.def(
      "validate",
      [](const ScenePtr& scene, py::object trajectory, const std::optional<double>& clearance,
         const std::optional<double>& min_margin, const std::optional<double>& speed,
         const std::optional<double>& acc, const std::optional<double>& rspeed,
         const std::optional<double>& racc) {
        cp::Trajectory t = trajectoryArgument(trajectory);
        // As `cannula validate`: what is not given is what the trajectory was made with (its
        // limits; its record's clearance, margin and capsule length, else plan's defaults).
        cp::ValidityOptions v = cp::recordedValidity(t);
        if (clearance) v.clearance = *clearance;
        if (min_margin) v.min_margin = *min_margin;
        const cp::JointLimits l = jointLimits(speed.value_or(t.limits.translation_speed),
                                              acc.value_or(t.limits.translation_acceleration),
                                              rspeed.value_or(t.limits.rotation_speed),
                                              racc.value_or(t.limits.rotation_acceleration));
        cp::TrajectoryCheck c;
        {
          py::gil_scoped_release release;
          c = cp::validateTrajectory(*scene, t, v, l);
        }
        py::dict d;
        d["status"] = cp::toString(c.status);
        d["valid"] = c.valid();
        d["message"] = c.message;
        d["waypoint"] = c.waypoint;
        // Only a motion that was checked has a clearance and a margin (a trajectory refused for
        // its speeds never got that far): None otherwise, as the command line leaves them out.
        const bool checked = !c.path.checked.empty();
        d["min_clearance"] = checked ? py::cast(c.path.min_clearance) : py::none();
        d["min_margin"] = checked ? py::cast(c.path.min_margin) : py::none();
        // As `cannula validate` warns: what the file brings of its own check that is looser
        // than plan's defaults, then where the scene's files differ from those recorded (a
        // trajectory without a record has nothing to compare: no file is hashed for it).
        cp::ValidationOverrides given;
        given.clearance = clearance.has_value();
        given.min_margin = min_margin.has_value();
        given.speed = speed.has_value();
        given.acceleration = acc.has_value();
        given.rotation_speed = rspeed.has_value();
        given.rotation_acceleration = racc.has_value();
        given.clearance_name = "clearance=";
        given.min_margin_name = "min_margin=";
        given.speed_name = "max_speed=";
        given.acceleration_name = "max_acceleration=";
        given.rotation_speed_name = "max_rotation_speed=";
        given.rotation_acceleration_name = "max_rotation_acceleration=";
        std::vector<std::string> warnings =
            cp::looserThanPlanDefaults(t, v, l, given, cp::messageUnits(*scene));
        if (t.record) {
          for (std::string& w : cp::recordedFileChanges(t, sceneDigests(*scene)))
            warnings.push_back(std::move(w));
        }
        d["warnings"] = warnings;
        return py::module_::import("types").attr("SimpleNamespace")(**d);
      },
      py::arg("scene"), py::arg("trajectory"), py::arg("clearance") = py::none(),
      py::arg("min_margin") = py::none(), py::arg("max_speed") = py::none(),
      py::arg("max_acceleration") = py::none(), py::arg("max_rotation_speed") = py::none(),
      py::arg("max_rotation_acceleration") = py::none(), R"doc(
Re-checks a trajectory (a Trajectory or the path of a trajectory JSON file) against the scene,
independently of how it was made, as `cannula validate` does: joint names, limits, speeds and
accelerations (m/s, m/s^2, rad/s, rad/s^2; default the limits the trajectory was timed with),
the snap-free motion with clearance (m) and min_margin (default those of its recorded query,
else 0.2 mm and 0.05), and the recorded states. Returns an object with status ("valid", "joint_mismatch",
"malformed", "outside_joint_limits", "speed_limit", "acceleration_limit", "invalid_motion",
"state_mismatch", "target_missed"), valid, message, waypoint (the first failing one, -1),
min_clearance (m) and min_margin over the checked motion (None when the check stopped before the
motion was checked), and warnings: a list of texts, as `cannula validate` warns: first one per
value the file brings of its own check that is looser than plan's defaults (a clearance below
0.2 mm, a limit above 10 mm/s, a target tolerance above 1 mm, ...: what "valid" was judged
against; planning::looserThanPlanDefaults), then one per input file of the scene (the scene
file, its robot, its environment files) that differs from the one the trajectory was planned
with, or per recorded file that differs now (cannula::planning::recordedFileChanges).)doc");

  // --- the tubes as meshes ----------------------------------------------------------------------
  m.def(
      "export_tubes",
      [](const ScenePtr& scene, const std::filesystem::path& path_file, py::object trajectory,
         py::object time, py::object translation, py::object rotation, int segments,
         double spacing) {
        const std::string path = path_file.string();
        const ck::RobotModel& model = scene->robot();
        cannula::environment::requireTubeMeshPath(path);
        requireNotAnInput(path, "path", *scene);
        // The arguments by their Python names (the library's checks name its option fields).
        if (segments < 3 || segments > 1024)
          throw Error("segments: expected 3 to 1024, got " + std::to_string(segments));
        requirePositiveLength(spacing, "spacing");
        ce::TubeMeshOptions options;
        options.segments = segments;
        options.max_spacing = spacing;
        ck::Configuration q;
        std::optional<ck::TubeVector> psi;
        py::dict d;
        if (!trajectory.is_none()) {
          if (!translation.is_none() || !rotation.is_none())
            throw Error("export_tubes: give a trajectory, or translation and rotation, not both");
          const cp::Trajectory t = trajectoryArgument(trajectory);
          cp::requireTrajectoryOf(t, model, "trajectory");
          // Default: the end, the robot deployed (as `cannula export`): a planned trajectory
          // starts fully retracted, with no surface to write.
          const cp::TrajectoryState state =
              cp::trajectoryStateAt(t, time.is_none() ? t.duration : numberArgument(time, "time"));
          q = state.q;
          psi = state.psi;
        } else {
          if (translation.is_none() || rotation.is_none())
            throw Error("export_tubes: give a trajectory, or translation and rotation");
          if (!time.is_none()) throw Error("export_tubes: time: only with a trajectory");
          q = configuration(model, vectorArgument(translation, "translation"),
                            vectorArgument(rotation, "rotation"));
        }
        if (const ck::LimitCheck c = model.checkLimits(q); !c.ok) {
          d["status"] = "outside_joint_limits";
          d["message"] = c.message;
          return py::module_::import("types").attr("SimpleNamespace")(**d);
        }
        ck::FkResult fk;
        std::vector<ce::TubeSurface> surfaces;
        {
          py::gil_scoped_release release;
          ck::KinematicsData data(model);
          if (psi) {
            data.psi = *psi;
            data.has_solution = true;
            fk = ck::forwardKinematics(model, data, q);
          } else {
            fk = ck::forwardKinematicsFromRest(model, data, q);
          }
          if (fk.status == ck::FkStatus::Ok)
            surfaces = ce::tubeSurfaces(model, data, q, scene->worldFromBase(), options);
        }
        if (fk.status != ck::FkStatus::Ok) {
          d["status"] = "not_converged";
          d["message"] = fk.message;
          return py::module_::import("types").attr("SimpleNamespace")(**d);
        }
        ce::writeTubeMeshes(surfaces, path, scene->metresPerUnit());
        py::list tubes;
        for (const ce::TubeSurface& t : surfaces) {
          py::dict e;
          e["tube"] = t.tube;
          e["name"] = t.name;
          e["vertices"] = t.mesh.vertices.size();
          e["triangles"] = t.mesh.triangles.size();
          tubes.append(e);
        }
        d["status"] = "ok";
        d["message"] = "";
        d["file"] = path;
        d["tubes"] = tubes;
        d["psi"] = fk.psi;
        return py::module_::import("types").attr("SimpleNamespace")(**d);
      },
      py::arg("scene"), py::arg("path"), py::arg("trajectory") = py::none(),
      py::arg("time") = py::none(), py::arg("translation") = py::none(),
      py::arg("rotation") = py::none(), py::arg("segments") = 32, py::arg("spacing") = 1e-3,
      R"doc(
Writes the tubes as closed triangle meshes, as `cannula export` does (environment/tube_mesh.hpp): of
a trajectory's state at `time` (s, default its end, the robot deployed; the joints interpolated
between its waypoints, psi from theirs) or of one configuration (translation, rotation: m, rad)
turned from rest; each tube the solid of its outer radius, in the scene's world frame and length
unit, by the extension of `path`: .stl, .ply, .obj or .glb, atomically. segments: vertices per ring
(3 to 1024); spacing (m): the largest distance between rings. Returns an object with status ("ok",
"outside_joint_limits", "not_converged"), message, file, tubes (tube 0-based, name, vertices,
triangles) and psi (rad). Raises cannula.Error, writing nothing, for a bad path (one of the files
the scene was made of among them), options or time, or a trajectory of another robot.)doc");

  // --- the viewer --------------------------------------------------------------------------
  m.def(
      "write_view",
      [](const ScenePtr& scene, const std::filesystem::path& path_file, py::object trajectory,
         py::object translation, py::object rotation, double spacing, py::object view_direction,
         const std::string& title) {
        const std::string path = path_file.string();
        const ck::RobotModel& model = scene->robot();
        cp::requireViewPath(path);
        requireNotAnInput(path, "path", *scene);
        requirePositiveLength(spacing, "spacing");
        cp::ViewOptions o;
        o.backbone_spacing = spacing;
        o.title = title;
        if (!view_direction.is_none())
          o.view_direction =
              point3(vectorArgument(view_direction, "view_direction"), "view_direction");
        py::dict d;
        cp::ViewPage page;
        if (!trajectory.is_none()) {
          if (!translation.is_none() || !rotation.is_none())
            throw Error("write_view: give a trajectory, or translation and rotation, not both");
          const cp::Trajectory t = trajectoryArgument(trajectory);
          py::gil_scoped_release release;
          page = cp::trajectoryView(*scene, t, o);
        } else {
          if (translation.is_none() || rotation.is_none())
            throw Error("write_view: give a trajectory, or translation and rotation");
          const ck::Configuration q =
              configuration(model, vectorArgument(translation, "translation"),
                            vectorArgument(rotation, "rotation"));
          if (const ck::LimitCheck c = model.checkLimits(q); !c.ok) {
            d["status"] = "outside_joint_limits";
            d["message"] = c.message;
            return py::module_::import("types").attr("SimpleNamespace")(**d);
          }
          ck::FkResult fk;
          {
            py::gil_scoped_release release;
            ck::KinematicsData data(model);
            fk = ck::forwardKinematicsFromRest(model, data, q);
            if (fk.status == ck::FkStatus::Ok)
              page = cp::stateView(*scene, q, data, fk.stability_margin, o);
          }
          if (fk.status != ck::FkStatus::Ok) {
            d["status"] = "not_converged";
            d["message"] = fk.message;
            return py::module_::import("types").attr("SimpleNamespace")(**d);
          }
        }
        cannula::io::writeFileAtomically(path, page.html);
        d["status"] = "ok";
        d["message"] = "";
        d["file"] = path;
        d["bytes"] = page.html.size();
        d["states"] = page.states;
        d["backbone_points"] = page.backbone_points;
        d["triangles"] = page.triangles;
        d["octree_leaves"] = page.octree_leaves;
        d["min_clearance"] = page.min_clearance;
        d["min_margin"] = page.min_margin;
        return py::module_::import("types").attr("SimpleNamespace")(**d);
      },
      py::arg("scene"), py::arg("path"), py::arg("trajectory") = py::none(),
      py::arg("translation") = py::none(), py::arg("rotation") = py::none(),
      py::arg("spacing") = 1e-3, py::arg("view_direction") = py::none(), py::arg("title") = "",
      R"doc(
Writes the page `cannula view` writes (planning/viewer.hpp): one self-contained HTML file that
opens offline, with the scene's airway (see-through, cut-away), obstacles, the tubes, the target
and a trajectory (a Trajectory or the path of a trajectory JSON file) animated, or one
configuration (translation, rotation: m, rad, one per tube) turned from rest as Scene.check does;
the point of least clearance and plots of clearance and stability margin over time. spacing (m):
the largest distance between backbone points; view_direction (3,): the first camera direction
(world frame). The file is written atomically. Returns an object with status ("ok",
"outside_joint_limits", "not_converged"), message, file, bytes, states, backbone_points,
triangles, octree_leaves, min_clearance (m, inf without obstacles), min_margin. Raises
cannula.Error, writing nothing, for a trajectory of another robot, bad options, a path that is
one of the files the scene was made of, too many backbone points or three.js missing (Debian's
libjs-three; or set CANNULA_THREE_JS_DIR).)doc");

  // --- task files ------------------------------------------------------------------------
  py::class_<cannula::io::PlanningTask>(
      m, "Task", "A planning task: id, world_from_base (4, 4) m, target (3,) m.")
      .def(py::init([](const std::string& id, const Eigen::Matrix4d& pose,
                       const Eigen::VectorXd& target) {
             if (id.empty()) throw Error("id: expected a non-empty string");
             cannula::io::PlanningTask t;
             t.id = id;
             t.world_from_base = isometry(pose, "world_from_base");
             t.target = point3(target, "target");
             return t;
           }),
           py::arg("id"), py::arg("world_from_base"), py::arg("target"))
      .def_readonly("id", &cannula::io::PlanningTask::id, "the task's id, as in its file")
      .def_property_readonly(
          "world_from_base",
          [](const cannula::io::PlanningTask& t) {
            return Eigen::Matrix4d(t.world_from_base.matrix());
          },
          "the robot base's pose in the world frame (4, 4), translation in m")
      .def_property_readonly(
          "target", [](const cannula::io::PlanningTask& t) { return Eigen::Vector3d(t.target); },
          "the tip target (3,) m, world frame")
      .def(py::pickle(
          [](const cannula::io::PlanningTask& t) {
            return py::make_tuple(t.id, Eigen::Matrix4d(t.world_from_base.matrix()),
                                  Eigen::Vector3d(t.target));
          },
          [](const py::tuple& s) {
            cannula::io::PlanningTask t;
            t.id = s[0].cast<std::string>();
            t.world_from_base.matrix() = s[1].cast<Eigen::Matrix4d>();
            t.target = s[2].cast<Eigen::Vector3d>();
            return t;
          }));
  m.def(
      "load_tasks",
      [](const std::filesystem::path& path_file) {
        const std::string path = path_file.string();
        const cannula::io::TaskFile f = cannula::io::loadTaskFile(path);
        py::dict d;
        d["source"] = f.source;
        d["mesh"] = f.mesh;
        d["tasks"] = f.tasks;
        return d;
      },
      py::arg("path"), R"doc(
Reads a task file (the `cannula tasks` format: `units` mm or m, optional `mesh`, `tasks` with
`id`, 4x4 `base_pose`, `target`; base poses within 1e-5 of rigid are re-orthonormalised).
Returns a dict: source, mesh (resolved against the file's directory; "" when it names none),
tasks (list of Task, SI).)doc");
  m.def("task_seed", &cp::taskSeed, py::arg("seed"), py::arg("id"),
        "the seed the task `id` gets in a run seeded `seed` (run_tasks, `cannula tasks`)");
  m.def(
      "check_task_options",
      [](const ScenePtr& scene, const cannula::io::PlanningTask& task,
         const std::optional<double>& time, std::uint64_t seed, const std::string& planner,
         double tolerance, double clearance, double min_margin, int iterations, int goal_attempts) {
        const cp::TaskRunOptions o = taskRunOptions(time, seed, 1, planner, tolerance, clearance,
                                                    min_margin, iterations, goal_attempts);
        cp::requirePlannerName(planner, "planner");
        cp::requireValid(cp::taskRequest(o.request_template, scene->robot(), task), scene->robot());
      },
      py::arg("scene"), py::arg("task"), py::arg("time") = py::none(), py::arg("seed") = 1,
      py::arg("planner") = "deploy", py::arg("tolerance") = 1e-3, py::arg("clearance") = 0.2e-3,
      py::arg("min_margin") = 0.05, py::arg("iterations") = 0, py::arg("goal_attempts") = 200,
      "Raises cannula.Error naming the option when run_tasks would refuse these options for this "
      "task (time in s, tolerance and clearance in m, iterations and goal_attempts, as "
      "run_tasks); runs nothing. What cannula.distributed checks before it submits anything.");
  m.def(
      "run_tasks",
      [](const ScenePtr& scene, const std::vector<cannula::io::PlanningTask>& tasks,
         const std::optional<double>& time, std::uint64_t seed, int jobs,
         const std::string& planner, double tolerance, double clearance, double min_margin,
         int iterations, int goal_attempts) {
        cp::TaskRunOptions o = taskRunOptions(time, seed, jobs, planner, tolerance, clearance,
                                              min_margin, iterations, goal_attempts);
        const InterruptPoll interrupt;
        o.request_template.should_stop = interrupt.poll();
        std::vector<cp::TaskOutcome> out;
        {
          py::gil_scoped_release release;
          out = cp::runTasks(*scene, tasks, o);
        }
        interrupt.rethrow();
        o.request_template.should_stop = nullptr;  // the rows' requests keep no poll
        py::list rows;
        for (const cp::TaskOutcome& t : out) {
          py::dict d;
          d["index"] = t.index;
          d["id"] = t.id;
          d["status"] = cp::toString(t.result.status);
          d["reason"] = cp::toString(t.result.failure.reason);
          d["explanation"] = t.result.failure.explanation;
          d["message"] = t.result.message;
          d["plan_time_s"] = t.result.total_time;
          d["goal_states"] = t.result.goal_states;
          d["min_clearance_m"] = t.min_clearance;
          d["min_margin"] = t.min_margin;
          d["target_error_m"] = t.target_error;
          d["path_vertices"] = t.result.path.size();
          d["seed"] = t.seed;
          d["failure"] = jsonToPython(cannula::cli::failureJson(t.result.failure, scene->robot()));
          d["plan"] = PyPlan{
              std::make_shared<ce::Scene>(scene->withBase(tasks[t.index].world_from_base)),
              t.result,
              cp::planRecord(cp::taskRequest(o.request_template, scene->robot(), tasks[t.index]),
                             t.result)};
          rows.append(d);
        }
        return rows;
      },
      py::arg("scene"), py::arg("tasks"), py::arg("time") = py::none(), py::arg("seed") = 1,
      py::arg("jobs") = 0, py::arg("planner") = "deploy", py::arg("tolerance") = 1e-3,
      py::arg("clearance") = 0.2e-3, py::arg("min_margin") = 0.05, py::arg("iterations") = 0,
      py::arg("goal_attempts") = 200, R"doc(
Plans every task on the scene's airway and robot (its base pose ignored: each task's is used),
as `cannula tasks` does: from the retracted robot, `time` s per task (default 5; with iterations
a safety net of 3600, as `cannula tasks --iterations`), each task seeded
task_seed(seed, id), on `jobs` threads (0: every core), GIL released; tolerance (m) the tip
target's, clearance (m) and min_margin the validity's; iterations > 0 and goal_attempts as
plan()'s deterministic mode (`cannula tasks --iterations`). Returns one dict per task,
in task order: index, id, status, reason, explanation, message, plan_time_s, goal_states,
min_clearance_m, min_margin, target_error_m (NaN unless solved), path_vertices, seed, failure
(dict) and plan (a PlanResult, whose trajectory() is the plan `cannula tasks` writes).)doc");

  // --- design objective ------------------------------------------------------------------
  namespace cd = cannula::design;
  // A design space file (design_space_file.hpp), or the built-in default space when none.
  const auto designSpace = [](const std::optional<std::string>& path) {
    return path ? cannula::io::loadDesignSpace(*path) : cd::defaultDesignSpace();
  };
  // The objective's options of DesignObjective and design_robot (`cannula design`'s), checked.
  const auto objectiveOptions = [](std::uint64_t seed, int jobs, int goal_attempts,
                                   int goal_restarts, int plan_iterations) {
    cd::ObjectiveOptions o;
    o.seed = seed;
    o.jobs = jobs;
    o.goal_attempts = goal_attempts;
    o.goal_restarts = goal_restarts;
    o.plan_iterations = plan_iterations;
    cd::requireValid(o);
    return o;
  };
  struct PyObjective {
    ScenePtr scene;  // kept alive: the objective refers to it
    std::shared_ptr<cd::Objective> objective;
    std::shared_ptr<std::mutex> mutex;  // evaluate() runs one call at a time
  };
  py::class_<PyObjective>(m, "DesignObjective", R"doc(
The objective `cannula design` maximises, over a task file in one airway: for a robot, the
number of tasks with a validated plan (cheap stages first: the target in the lumen, reach with
the walls ignored, a collision-free goal, then an RRT-Connect plan of a fixed iteration count),
ties broken by the secondary tasks solved, then by clearance. Deterministic for a seed (counts,
not wall-clock budgets), whatever the number of threads. DesignObjective(scene, tasks, seed=1,
jobs=1, secondary_tasks=[], space=None, goal_attempts=48, goal_restarts=4, plan_iterations=1500): `scene` gives the airway (a lumen) and `tasks` (list of
Task) the bases and targets; `secondary_tasks` (Task list, same airway) only break ties between
robots solving equally many `tasks` (`cannula design --secondary-tasks`); `space`, a design space
file (`cannula design --space`; None: the built-in default space), gives the thinnest tube of the
target screening; goal_attempts (48: IK queries for goal configurations per task), goal_restarts
(4: IK restarts per query) and plan_iterations (1500: RRT-Connect iterations) are the budgets of
`cannula design --goal-attempts --goal-restarts --plan-iterations`.)doc")
      .def(py::init([designSpace, objectiveOptions](
                        const ScenePtr& scene, const std::vector<cannula::io::PlanningTask>& tasks,
                        std::uint64_t seed, int jobs,
                        const std::vector<cannula::io::PlanningTask>& secondary,
                        const std::optional<std::filesystem::path>& space_file, int goal_attempts,
                        int goal_restarts, int plan_iterations) {
             const cd::ObjectiveOptions o =
                 objectiveOptions(seed, jobs, goal_attempts, goal_restarts, plan_iterations);
             const cd::DesignSpace space = designSpace(
                 space_file ? std::optional<std::string>(space_file->string()) : std::nullopt);
             std::shared_ptr<cd::Objective> objective;
             {
               // Screening the tasks (a point-in-mesh test and a distance query per task and
               // lumen) grows with the task file.
               py::gil_scoped_release release;
               objective = std::make_shared<cd::Objective>(*scene, tasks, space, o, secondary);
             }
             return PyObjective{scene, objective, std::make_shared<std::mutex>()};
           }),
           py::arg("scene"), py::arg("tasks"), py::arg("seed") = 1, py::arg("jobs") = 1,
           py::arg("secondary_tasks") = std::vector<cannula::io::PlanningTask>{},
           py::arg("space") = py::none(),
           py::arg("goal_attempts") = cd::ObjectiveOptions{}.goal_attempts,
           py::arg("goal_restarts") = cd::ObjectiveOptions{}.goal_restarts,
           py::arg("plan_iterations") = cd::ObjectiveOptions{}.plan_iterations)
      .def(
          "evaluate",
          [](const PyObjective& o, const RobotPtr& robot) {
            cd::Evaluation e;
            {
              py::gil_scoped_release release;
              std::lock_guard<std::mutex> lock(*o.mutex);
              e = o.objective->evaluate(std::shared_ptr<const ck::RobotModel>(robot));
            }
            py::dict d;
            d["solved"] = e.solved;
            d["min_clearance_m"] = e.min_clearance;
            d["score"] = e.score;
            d["secondary_solved"] = e.secondary_solved;
            const auto outcomes = [](const std::vector<cd::TaskOutcome>& list) {
              py::list out;
              for (const cd::TaskOutcome& t : list) {
                py::dict x;
                x["id"] = t.id;
                x["stage"] = cd::toString(t.stage);
                // As `cannula design --json`: the closest tip only where the reach stage ended
                // the task, the plan's clearance and margin only where it was solved.
                const bool solved = t.stage == cd::TaskStage::Solved;
                x["target_wall_distance_m"] = t.target_wall_distance;
                x["closest_tip_distance_m"] = t.stage == cd::TaskStage::OutOfReach
                                                  ? py::cast(t.closest_tip_distance)
                                                  : py::none();
                x["goal_states"] = t.goal_states;
                x["min_clearance_m"] = solved ? py::cast(t.min_clearance) : py::none();
                x["min_margin"] = solved ? py::cast(t.min_margin) : py::none();
                out.append(x);
              }
              return out;
            };
            d["tasks"] = outcomes(e.tasks);
            d["secondary"] = outcomes(e.secondary);
            return d;
          },
          py::arg("robot"), R"doc(
Evaluates a robot (any Robot whose base fits the tasks): a dict with solved (tasks with a
validated plan), min_clearance_m (the smallest clearance over the solved plans, 0 if none),
score (solved plus a tie-break below 1: the secondary tasks solved, then clearance), tasks (per
task, in order: id, stage ("solved", "no_path", "no_goal", "out_of_reach",
"target_outside_lumen", "target_near_wall", ...), target_wall_distance_m (signed: the target's depth inside the
lumen, negative outside it; PlanResult.failure gives the unsigned distance with target_inside),
closest_tip_distance_m (out_of_reach only, else None), goal_states, min_clearance_m and
min_margin (solved only, else None)), secondary_solved and secondary (the same per secondary
task).)doc")
      .def_property_readonly(
          "excluded_tasks", [](const PyObjective& o) { return o.objective->excludedTasks(); },
          "indices of the tasks no design can solve (base or target outside "
          "the lumen, or target too near its wall); the indices run on from the tasks into "
          "secondary_tasks");

  // --- calibration -----------------------------------------------------------------------
  m.def(
      "read_snap_data",
      [](const std::filesystem::path& path_file) {
        const std::string path = path_file.string();
        const cal::SnapData d = cal::readSnapData(path);
        Eigen::VectorXd l(static_cast<Eigen::Index>(d.measurements.size()));
        Eigen::VectorXd a(l.size());
        for (Eigen::Index k = 0; k < l.size(); ++k) {
          l[k] = d.measurements[static_cast<std::size_t>(k)].overlap;
          a[k] = d.measurements[static_cast<std::size_t>(k)].relative_rotation;
        }
        return py::make_tuple(l, a);
      },
      py::arg("path"),
      "(overlaps (m), relative rotations at the snap (rad)) of a snap file (CSV: overlap_mm, "
      "angle_deg), as `cannula calibrate bifurcation --data` reads it.");
  m.def(
      "fit_bifurcation",
      [](const Eigen::VectorXd& overlaps, const Eigen::VectorXd& rotations, double confidence) {
        if (overlaps.size() != rotations.size())
          throw Error("overlaps, relative_rotations: expected the same number of values, got " +
                      std::to_string(overlaps.size()) + " and " + std::to_string(rotations.size()));
        std::vector<cal::SnapMeasurement> data;
        for (Eigen::Index k = 0; k < overlaps.size(); ++k)
          data.push_back({overlaps[k], rotations[k]});
        cal::BifurcationFitOptions o;
        o.confidence = confidence;
        cal::BifurcationFit f;
        {
          py::gil_scoped_release release;
          f = cal::fitBifurcation(data, o);
        }
        py::dict d;
        d["status"] = cal::toString(f.status);
        d["message"] = f.message;
        d["beta"] = f.beta;
        d["beta_se"] = f.beta_se;
        d["ci"] = py::make_tuple(f.ci_low, f.ci_high);
        d["cessation_overlap"] = f.cessation_overlap;
        d["residuals"] = f.residuals;
        d["rms"] = f.rms;
        d["no_snap"] = f.no_snap;
        d["iterations"] = f.iterations;
        d["studentized_residuals"] = f.studentized_residuals;
        d["outlier_threshold"] = f.outlier_threshold;
        d["outliers"] = f.outliers;
        std::vector<std::string> warnings;
        for (const cal::FitWarning& w : f.warnings) {
          warnings.push_back(
              (w.measurement >= 0 ? "measurement " + std::to_string(w.measurement) + ": " : "") +
              w.message);
        }
        d["warnings"] = warnings;
        warnPlausibility(warnings);
        return d;
      },
      py::arg("overlaps"), py::arg("relative_rotations"), py::arg("confidence") = 0.95, R"doc(
The bifurcation calibration of `cannula calibrate bifurcation`: beta (1/m) of the two-tube
snap law fitted to snaps measured at curved overlaps (m) and relative rotations (rad, above pi),
with its standard error and confidence interval. Returns a dict: status ("ok",
"ill_conditioned", "not_converged"), message, beta, beta_se, ci (low, high), cessation_overlap
(m), residuals (rad), rms (rad), no_snap (indices), iterations, studentized_residuals,
outlier_threshold, outliers (indices), warnings (list of str). Each warning (an outlier, an
overlap below 1 mm or above 2 m, a rotation above 720 degrees, data without scatter; README,
"Calibration") is also warned as cannula.PlausibilityWarning; the fit is unchanged by them.)doc");
  m.def(
      "calibrate_shape",
      [](const RobotPtr& robot, const std::filesystem::path& data_file,
         const std::optional<std::filesystem::path>& registration_file, double rotation_radius) {
        const std::string data_path = data_file.string();
        const std::optional<std::string> registration_path =
            registration_file ? std::optional<std::string>(registration_file->string())
                              : std::nullopt;
        cal::requireShapeCalibrationRobot(*robot);
        const std::vector<cal::ShapeMeasurement> data = cal::readShapeData(data_path, *robot);
        cal::ShapeFitOptions o;
        o.rotation_radius = rotation_radius;
        cal::BaseFrame start;
        std::string from = "nominal_model_points";
        if (registration_path) {
          std::vector<Eigen::Vector3d> base, world;
          cal::readRegistrationData(*registration_path, base, world);
          start = cal::registerBaseFrame(base, world);
          from = "registration";
        } else {
          start = cal::nominalStartFrame(*robot, data);
        }
        cal::ShapeCalibration c;
        {
          py::gil_scoped_release release;
          c = cal::calibrateShape(*robot, data, start, from, o);
        }
        py::dict d;
        d["status"] = cal::toString(c.torsion.status);
        d["start_frame_from"] = c.start_frame_from;
        d["points"] = data.size();
        d["torsion"] = shapeFitDict(c.torsion);
        d["torsionless"] = shapeFitDict(c.torsionless);
        return d;
      },
      py::arg("robot"), py::arg("data"), py::arg("registration") = py::none(),
      py::arg("rotation_radius") = 0.349, R"doc(
The shape calibration of `cannula calibrate shape`: the transmission (torsion) and the
torsionless model of a two-tube robot fitted to measured points (the CSV file `data`, mm and
deg) from a start frame registered from `registration` points (CSV) or from the nominal model's
predictions, the rotation kept within rotation_radius (rad) of the start. Returns a dict:
status (the torsion fit's), start_frame_from, points, and per model (torsion, torsionless):
status, parameter_names, start_parameters, fitted_parameters (b1 1/m, b2 for the torsion model;
B for the torsionless one), standard_errors, ci95, B_fixed (the torsion model's k1/k2, held at its
nominal value), start_frame_position and fitted_frame_position (m, world frame),
start_frame_rotation and fitted_frame_rotation (rotation vectors, rad), the frame's
frame_position_standard_errors (m), frame_rotation_standard_errors (rad), frame_position_ci95 and
frame_rotation_ci95 ((low, high) pairs), sum_of_distances_before and _after (m), tip errors before
and after (m), errors_after (m, per point), residual_sd (m), degrees_of_freedom, intervals_valid,
rotation_at_bound, parameters_at_bound, iterations.)doc");

  // --- design search ---------------------------------------------------------------------
  m.def(
      "design_robot",
      [designSpace, objectiveOptions](
          const ScenePtr& scene, const std::vector<cannula::io::PlanningTask>& tasks, double time,
          std::uint64_t seed, int jobs, int generations, int population,
          const std::vector<cannula::io::PlanningTask>& secondary, bool prune, int restart_after,
          const std::optional<std::filesystem::path>& space_path,
          const std::vector<std::filesystem::path>& init, int goal_attempts, int goal_restarts,
          int plan_iterations) {
        const std::optional<std::string> space_file =
            space_path ? std::optional<std::string>(space_path->string()) : std::nullopt;
        const cd::ObjectiveOptions oo =
            objectiveOptions(seed, jobs, goal_attempts, goal_restarts, plan_iterations);
        const cd::DesignSpace space = designSpace(space_file);
        cd::SearchOptions so;
        so.time = time;
        so.seed = seed;
        so.generations = generations;
        so.population = population;
        so.prune = prune;
        so.restart_after = restart_after;
        for (const std::filesystem::path& file : init)
          so.initial.push_back(
              cd::designOfRobot(space, cannula::io::loadRobotSpec(file.string()), file.string()));
        const InterruptPoll interrupt;
        so.should_stop = interrupt.poll();
        cd::SearchResult r;
        {
          py::gil_scoped_release release;
          cd::Objective objective(*scene, tasks, space, oo, secondary);
          r = cd::searchDesign(objective, so);
        }
        interrupt.rethrow();
        py::dict d;
        d["robot_yaml"] = cd::robotYaml(
            space, r.design,
            {"Designed by cannula.design_robot (seed " + std::to_string(seed) + ", design space " +
                 space.source + "): " + std::to_string(r.evaluation.solved) + " of " +
                 std::to_string(tasks.size()) + " tasks solved" +
                 (secondary.empty()
                      ? std::string()
                      : ", and " + std::to_string(r.evaluation.secondary_solved) + " of " +
                            std::to_string(secondary.size()) + " secondary tasks") +
                 ".",
             ""},
            "designed");
        d["solved"] = r.evaluation.solved;
        d["score"] = r.evaluation.score;
        d["min_clearance_m"] = r.evaluation.min_clearance;
        const auto stages = [](const std::vector<cd::TaskOutcome>& outcomes) {
          py::list out;
          for (const cd::TaskOutcome& t : outcomes)
            out.append(py::make_tuple(t.id, cd::toString(t.stage)));
          return out;
        };
        d["tasks"] = stages(r.evaluation.tasks);
        d["secondary"] = stages(r.evaluation.secondary);
        d["secondary_solved"] = r.evaluation.secondary_solved;
        d["generations"] = r.generations;
        d["evaluations"] = r.evaluations;
        d["pruned_evaluations"] = r.pruned;
        d["restarts"] = r.restarts;
        d["time"] = r.time;
        d["stopped_by"] = r.stopped_by;
        d["space"] = space.source;
        return d;
      },
      py::arg("scene"), py::arg("tasks"), py::arg("time") = 600.0, py::arg("seed") = 1,
      py::arg("jobs") = 1, py::arg("generations") = 0,
      py::arg("population") = cd::SearchOptions{}.population,
      py::arg("secondary_tasks") = std::vector<cannula::io::PlanningTask>{},
      py::arg("prune") = true, py::arg("restart_after") = cd::SearchOptions{}.restart_after,
      py::arg("space") = py::none(), py::arg("init") = std::vector<std::filesystem::path>{},
      py::arg("goal_attempts") = cd::ObjectiveOptions{}.goal_attempts,
      py::arg("goal_restarts") = cd::ObjectiveOptions{}.goal_restarts,
      py::arg("plan_iterations") = cd::ObjectiveOptions{}.plan_iterations, R"doc(
`cannula design` from Python, in the design space of the file `space` (`cannula design
--space`; None: the built-in default space of bronchoscope-deployed 3-tube robots):
self-adaptive differential evolution (pagmo2) over the DesignObjective of the tasks, for at most
`time` s (0: no time bound) and `generations` (0: no generation bound; one of the two is
needed), seeded; `secondary_tasks` break ties as in
DesignObjective. Returns a dict: robot_yaml (the robot file of the best design; write it and
load_robot it), solved, score, min_clearance_m, tasks ((id, stage) per task), secondary (the
same per secondary task), secondary_solved, generations, evaluations, pruned_evaluations (those
stopped early: trials that could not solve as many tasks as the design they compete with; `prune`
False evaluates every trial in full, and the search takes the same steps), restarts (times the
population was drawn afresh around the best design after `restart_after` generations in a row
without a task more solved; 0: never), time (s), stopped_by, space (the space's source: its file,
or the built-in default's name). An invalid space file raises cannula.Error naming the file and
the key, and so, before any design is tried, do a space whose robots no robot file holds and a
task file whose tasks are all out for any robot (base or target outside the lumen). `init`, robot files of the space (`cannula design --init`), join the initial population
(the rest is drawn from the seed); a robot that is not of the space raises cannula.Error naming
the file and its first difference. goal_attempts, goal_restarts and plan_iterations are the
objective's budgets of `cannula design --goal-attempts --goal-restarts --plan-iterations` (IK
queries for goal configurations per task, IK restarts per query, RRT-Connect iterations), as for
DesignObjective.)doc");
}
