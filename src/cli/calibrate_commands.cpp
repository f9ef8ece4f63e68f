/// \file
/// `cannula parameters` and `cannula calibrate bifurcation|shape` (calibrate_commands.hpp).

#include "calibrate_commands.hpp"

#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cannula/calibration/bifurcation_fit.hpp"
#include "cannula/calibration/parameters.hpp"
#include "cannula/calibration/shape_fit.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/error.hpp"
#include "cli_util.hpp"

namespace cannula::cli {

namespace {

using json = nlohmann::json;
namespace cal = cannula::calibration;

const char* calibrateFooter() {
  return "Exit codes: 0 ok, 2 invalid input (bad or too few data, NaN, angles at or below 180 "
         "degrees, unreadable files), 9 the fit is ill-conditioned or did not converge (the "
         "result is still printed, with its status), 1 internal error.";
}

// --- CSV ----------------------------------------------------------------------------------------

/// A CSV table: the header's column names and the data rows with their line numbers. Blank lines
/// and lines starting with '#' are skipped.
struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::vector<int> lines;
  std::string path;

  int column(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i) {
      if (header[i] == name) return static_cast<int>(i);
    }
    return -1;
  }
  std::string where(std::size_t row) const { return path + ": line " + std::to_string(lines[row]); }
};

std::vector<std::string> splitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream s(line);
  while (std::getline(s, cell, ',')) out.emplace_back(trim(cell));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

Table readCsv(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open the data file");
  Table t;
  t.path = path;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string_view content = trim(line);
    if (content.empty() || content.front() == '#') continue;
    std::vector<std::string> cells = splitCsv(line);
    if (t.header.empty()) {
      t.header = cells;
      continue;
    }
    if (cells.size() != t.header.size()) {
      throw Error(path + ": line " + std::to_string(number) + ": expected " +
                  std::to_string(t.header.size()) + " comma-separated values, got " +
                  std::to_string(cells.size()));
    }
    t.rows.push_back(std::move(cells));
    t.lines.push_back(number);
  }
  if (t.header.empty()) throw Error(path + ": expected a CSV header line, got an empty file");
  return t;
}

double cell(const Table& t, std::size_t row, int col) {
  const std::string& name = t.header[static_cast<std::size_t>(col)];
  return parseFinite(t.rows[row][static_cast<std::size_t>(col)], t.where(row) + ": " + name, "")
      .value;
}

int requireColumn(const Table& t, const std::string& name) {
  const int c = t.column(name);
  if (c < 0) throw Error(t.path + ": header: expected a column '" + name + "', got none");
  return c;
}

std::string textOf(double v) { return fmt(v); }

json estimate(const cal::Estimate& e) {
  return {{"nominal", number(e.nominal)}, {"sd", number(e.sd)}};
}

int fitExit(cal::FitStatus s) { return s == cal::FitStatus::Ok ? kExitOk : kExitFitFailed; }

// --- parameters ---------------------------------------------------------------------------------

struct ParametersArgs {
  std::string robot, tubes;
  bool json = false;
};

/// The tube pair: "--tubes a,b" by name or 1-based number; default the two tubes of a 2-tube
/// robot.
std::pair<int, int> tubePair(const kinematics::RobotSpec& spec, const std::string& text) {
  const int n = static_cast<int>(spec.tubes.size());
  if (text.empty()) {
    if (n != 2) {
      throw Error(
          "--tubes: expected the two tubes to use (names or numbers from 1, outermost "
          "first) for a robot of " +
          std::to_string(n) + " tubes, got none");
    }
    return {0, 1};
  }
  const std::vector<std::string> parts = splitCsv(text);
  if (parts.size() != 2) throw Error("--tubes: expected two tubes a,b, got '" + text + "'");
  int idx[2];
  for (int k = 0; k < 2; ++k) {
    idx[k] = -1;
    for (int i = 0; i < n; ++i) {
      if (spec.tubes[static_cast<std::size_t>(i)].name == parts[static_cast<std::size_t>(k)] ||
          std::to_string(i + 1) == parts[static_cast<std::size_t>(k)]) {
        idx[k] = i;
      }
    }
    if (idx[k] < 0) {
      throw Error("--tubes: expected a tube name or a number from 1 to " + std::to_string(n) +
                  ", got '" + parts[static_cast<std::size_t>(k)] + "'");
    }
  }
  if (idx[0] >= idx[1]) {
    throw Error("--tubes: expected the outer tube first, got '" + text + "'");
  }
  return {idx[0], idx[1]};
}

int runParameters(const ParametersArgs& a) {
  const kinematics::RobotModel model = io::loadRobot(a.robot);
  kinematics::RobotSpec spec;
  spec.name = model.name();
  spec.torsion = model.torsion();
  for (const kinematics::Tube& t : model.tubes()) spec.tubes.push_back(t.spec);
  const std::vector<io::TubeTolerances> tol = io::loadRobotTolerances(a.robot);
  std::vector<cal::TubeUncertainty> u;
  for (const io::TubeTolerances& t : tol) {
    cal::TubeUncertainty x;
    const double k = cal::kSdPerTolerance;
    x.outer_diameter = k * t.outer_diameter;
    x.inner_diameter = k * t.inner_diameter;
    x.youngs_modulus = k * t.youngs_modulus;
    x.poisson_ratio = k * t.poisson_ratio;
    x.shear_modulus = k * t.shear_modulus;
    x.transmission_length = k * t.transmission_length;
    x.curvature = k * t.curvature;
    x.poisson = t.poisson_ratio_given;
    u.push_back(x);
  }
  const auto [outer, inner] = tubePair(spec, a.tubes);
  cal::PhysicalParameters p;
  try {
    p = cal::physicalParameters(spec, u, outer, inner);
  } catch (const Error& e) {
    throw Error(a.robot + ": " + e.what());
  }
  if (a.json) {
    json q = json::array();
    for (std::size_t k = 0; k < p.quantities.size(); ++k) {
      q.push_back({{"name", p.quantities[k]},
                   {"nominal", number(p.x[static_cast<Eigen::Index>(k)])},
                   {"sd", number(p.x_sd[static_cast<Eigen::Index>(k)])}});
    }
    json cov = json::array();
    for (int i = 0; i < 4; ++i) {
      json row = json::array();
      for (int j = 0; j < 4; ++j) row.push_back(number(p.covariance(i, j)));
      cov.push_back(row);
    }
    emit({{"command", "parameters"},
          {"robot", a.robot},
          {"tubes",
           {spec.tubes[static_cast<std::size_t>(outer)].name,
            spec.tubes[static_cast<std::size_t>(inner)].name}},
          {"b1", estimate(p.b1)},
          {"b2", estimate(p.b2)},
          {"beta", estimate(p.beta)},
          {"B", estimate(p.B)},
          {"cessation_overlap", number(1.0 / std::abs(p.beta.nominal))},
          {"covariance", cov},
          {"tolerance_convention", "a tolerance is a 2-sigma bound: sd = tolerance / 2"},
          {"quantities", q},
          {"units",
           {{"b1", "1/m"},
            {"b2", "1"},
            {"beta", "1/m"},
            {"B", "1"},
            {"cessation_overlap", "m"},
            {"quantities", "SI"}}}});
  } else {
    std::cout << "tubes " << spec.tubes[static_cast<std::size_t>(outer)].name << ", "
              << spec.tubes[static_cast<std::size_t>(inner)].name
              << " (sd from the tolerances, sd = tolerance / 2)\n"
              << "b1   = " << fmt(p.b1.nominal) << " +- " << fmt(p.b1.sd) << " 1/m\n"
              << "b2   = " << fmt(p.b2.nominal) << " +- " << fmt(p.b2.sd) << "\n"
              << "beta = " << fmt(p.beta.nominal) << " +- " << fmt(p.beta.sd) << " 1/m\n"
              << "B    = " << fmt(p.B.nominal) << " +- " << fmt(p.B.sd) << "\n";
  }
  return kExitOk;
}

// --- calibrate bifurcation ----------------------------------------------------------------------

struct BifurcationArgs {
  std::string data, confidence;
  bool json = false;
};

int runCalibrateBifurcation(const BifurcationArgs& a) {
  const Table t = readCsv(a.data);
  const int co = requireColumn(t, "overlap_mm"), ca = requireColumn(t, "angle_deg");
  if (t.header.size() != 2) {
    throw Error(a.data + ": header: expected exactly overlap_mm,angle_deg, got " +
                std::to_string(t.header.size()) + " columns");
  }
  std::vector<cal::SnapMeasurement> data;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    const double l = cell(t, r, co), deg = cell(t, r, ca);
    if (!(l > 0.0)) {
      throw Error(t.where(r) + ": overlap_mm: expected a positive overlap, got " + textOf(l));
    }
    if (!(deg > 180.0)) {
      throw Error(t.where(r) +
                  ": angle_deg: expected a relative rotation above 180 degrees (a snap is "
                  "impossible at or below it), got " +
                  textOf(deg));
    }
    data.push_back({l * 1e-3, toRadians(deg)});
  }
  if (data.size() < 2) {
    throw Error(a.data +
                ": expected at least 2 measurements (one parameter and one degree of "
                "freedom for its error), got " +
                std::to_string(data.size()));
  }
  cal::BifurcationFitOptions o;
  if (!a.confidence.empty()) {
    const Number c = parseFinite(a.confidence, "--confidence", "");
    if (!(c.value > 0.0 && c.value < 1.0)) {
      throw Error("--confidence: expected a number in (0, 1), got '" + c.text + "'");
    }
    o.confidence = c.value;
  }
  const cal::BifurcationFit f = cal::fitBifurcation(data, o);
  json residuals = json::array(), no_snap = json::array();
  for (double r : f.residuals) residuals.push_back(number(toDegrees(r)));
  for (int k : f.no_snap) {
    const std::size_t ks = static_cast<std::size_t>(k);
    no_snap.push_back({{"line", t.lines[ks]},
                       {"overlap_mm", number(data[ks].overlap * 1e3)},
                       {"angle_deg", number(toDegrees(data[ks].relative_rotation))}});
  }
  if (a.json) {
    emit({{"command", "calibrate bifurcation"},
          {"data", a.data},
          {"status", cal::toString(f.status)},
          {"message", f.message},
          {"measurements", data.size()},
          {"beta", number(f.beta)},
          {"beta_se", number(f.beta_se)},
          {"confidence", o.confidence},
          {"beta_ci95", {number(f.ci_low), number(f.ci_high)}},
          {"cessation_overlap", number(f.cessation_overlap)},
          {"residuals_deg", residuals},
          {"rms_deg", number(toDegrees(f.rms))},
          {"no_snap", no_snap},
          {"units", {{"beta", "1/m"}, {"cessation_overlap", "m"}}}});
  } else {
    std::cout << "status " << cal::toString(f.status) << (f.message.empty() ? "" : ": ")
              << f.message << "\nbeta = " << fmt(f.beta) << " 1/m, se " << fmt(f.beta_se)
              << ", CI [" << fmt(f.ci_low) << ", " << fmt(f.ci_high) << "]\n"
              << "cessation overlap " << fmt(f.cessation_overlap * 1e3) << " mm, rms residual "
              << fmt(toDegrees(f.rms)) << " deg\n";
    for (const json& p : no_snap) {
      std::cout << "no snap possible at line " << p["line"] << " (overlap "
                << fmt(p["overlap_mm"].get<double>()) << " mm) for the fitted beta\n";
    }
  }
  if (!f.no_snap.empty()) {
    std::cerr << "cannula: calibrate bifurcation: " << f.no_snap.size()
              << " measurement(s) lie below the cessation overlap of the fitted beta (see "
                 "no_snap)\n";
  }
  return fitExit(f.status);
}

// --- calibrate shape ----------------------------------------------------------------------------

struct ShapeArgs {
  std::string robot, data, registration, rotation_radius;
  bool json = false;
};

json frameJson(const cal::BaseFrame& f) {
  return {
      {"position_mm",
       {number(f.position.x() * 1e3), number(f.position.y() * 1e3), number(f.position.z() * 1e3)}},
      {"rotation_vector",
       {number(f.rotation.x()), number(f.rotation.y()), number(f.rotation.z())}}};
}

json fitJson(const cal::ShapeFitResult& r) {
  json params = json::object();
  for (std::size_t k = 0; k < r.parameter_names.size(); ++k) {
    params[r.parameter_names[k]] = {{"start", number(r.start_parameters[k])},
                                    {"fitted", number(r.fitted_parameters[k])}};
  }
  json j = {{"status", cal::toString(r.status)},
            {"message", r.message},
            {"parameters", params},
            {"start_frame", frameJson(r.start_frame)},
            {"fitted_frame", frameJson(r.fitted_frame)},
            {"rotation_at_bound", r.rotation_at_bound},
            {"tip_error_mm",
             {{"mean_before", number(r.mean_tip_error_before * 1e3)},
              {"max_before", number(r.max_tip_error_before * 1e3)},
              {"mean_after", number(r.mean_tip_error_after * 1e3)},
              {"max_after", number(r.max_tip_error_after * 1e3)}}},
            {"sum_of_distances_mm",
             {{"before", number(r.sum_before * 1e3)}, {"after", number(r.sum_after * 1e3)}}},
            {"iterations", r.iterations}};
  if (r.model == kinematics::TorsionModel::Transmission) j["B_fixed"] = number(r.B);
  // Uncertainty (shape_fit.hpp: least-squares covariance at the optimum, nlinfit + nlparci).
  for (std::size_t k = 0; k < r.parameter_names.size() && k < r.standard_errors.size(); ++k) {
    j[r.parameter_names[k]] = {{"value", number(r.fitted_parameters[k])},
                               {"se", number(r.standard_errors[k])},
                               {"ci95", {number(r.ci95[k][0]), number(r.ci95[k][1])}}};
  }
  const auto vec = [](const Eigen::Vector3d& v, double scale) {
    return json{number(v.x() * scale), number(v.y() * scale), number(v.z() * scale)};
  };
  j["frame_uncertainty"] = {{"position_mm",
                             {{"value", vec(r.fitted_frame.position, 1e3)},
                              {"se", vec(r.frame_standard_errors.position, 1e3)},
                              {"ci95_low", vec(r.position_ci95[0], 1e3)},
                              {"ci95_high", vec(r.position_ci95[1], 1e3)}}},
                            {"rotation_vector",
                             {{"value", vec(r.fitted_frame.rotation, 1.0)},
                              {"se", vec(r.frame_standard_errors.rotation, 1.0)},
                              {"ci95_low", vec(r.rotation_ci95[0], 1.0)},
                              {"ci95_high", vec(r.rotation_ci95[1], 1.0)}}}};
  j["intervals_valid"] = r.intervals_valid;
  j["degrees_of_freedom"] = r.degrees_of_freedom;
  j["residual_sd_mm"] = number(r.residual_sd * 1e3);
  return j;
}

int runCalibrateShape(const ShapeArgs& a) {
  const kinematics::RobotModel model = io::loadRobot(a.robot);
  kinematics::RobotSpec spec;
  spec.name = model.name();
  spec.torsion = model.torsion();
  for (const kinematics::Tube& t : model.tubes()) spec.tubes.push_back(t.spec);
  const int n = model.tubeCount();
  if (n != 2) {
    throw Error(a.robot + ": expected a two-tube robot for the shape calibration, got " +
                std::to_string(n) + " tubes");
  }
  const Table t = readCsv(a.data);
  const int ck = requireColumn(t, "kind"), cs = requireColumn(t, "arc_mm");
  const int cx = requireColumn(t, "x_mm"), cy = requireColumn(t, "y_mm"),
            cz = requireColumn(t, "z_mm");
  std::vector<int> cp, ca;
  for (int i = 1; i <= n; ++i) {
    cp.push_back(requireColumn(t, "p" + std::to_string(i) + "_mm"));
    ca.push_back(requireColumn(t, "a" + std::to_string(i) + "_deg"));
  }
  if (static_cast<int>(t.header.size()) != 5 + 2 * n) {
    throw Error(a.data +
                ": header: expected kind,arc_mm,p1_mm,a1_deg,p2_mm,a2_deg,x_mm,y_mm,"
                "z_mm (any order), got " +
                std::to_string(t.header.size()) + " columns");
  }
  std::vector<cal::ShapeMeasurement> data;
  for (std::size_t r = 0; r < t.rows.size(); ++r) {
    cal::ShapeMeasurement m;
    const std::string& kind = t.rows[r][static_cast<std::size_t>(ck)];
    if (kind == "tip") {
      m.kind = cal::PointKind::Tip;
    } else if (kind == "outer_end") {
      m.kind = cal::PointKind::OuterEnd;
    } else if (kind == "fiducial") {
      m.kind = cal::PointKind::Fiducial;
      m.arc_length = cell(t, r, cs) * 1e-3;
    } else {
      throw Error(t.where(r) + ": kind: expected tip, outer_end or fiducial, got '" + kind + "'");
    }
    m.q.translation.resize(n);
    m.q.rotation.resize(n);
    for (int i = 0; i < n; ++i) {
      m.q.translation[i] = cell(t, r, cp[static_cast<std::size_t>(i)]) * 1e-3;
      m.q.rotation[i] = toRadians(cell(t, r, ca[static_cast<std::size_t>(i)]));
    }
    m.measured = Eigen::Vector3d(cell(t, r, cx), cell(t, r, cy), cell(t, r, cz)) * 1e-3;
    const kinematics::LimitCheck lc = model.checkLimits(m.q);
    if (!lc.ok)
      throw Error(t.where(r) + ": expected joint values within the limits, got " + lc.message);
    data.push_back(m);
  }
  if (data.size() < 3) {
    throw Error(a.data + ": expected at least 3 measured points, got " +
                std::to_string(data.size()));
  }
  cal::ShapeFitOptions o;
  if (!a.rotation_radius.empty()) {
    o.rotation_radius = toRadians(parsePositive(a.rotation_radius, "--rotation-radius").value);
  }
  // The start frame: a registration of known points, or of the nominal model's predictions.
  cal::BaseFrame start;
  std::string start_from;
  if (!a.registration.empty()) {
    const Table rt = readCsv(a.registration);
    const char* names[] = {"base_x_mm", "base_y_mm", "base_z_mm", "x_mm", "y_mm", "z_mm"};
    int c[6];
    for (int k = 0; k < 6; ++k) c[k] = requireColumn(rt, names[k]);
    std::vector<Eigen::Vector3d> base, world;
    for (std::size_t r = 0; r < rt.rows.size(); ++r) {
      base.emplace_back(Eigen::Vector3d(cell(rt, r, c[0]), cell(rt, r, c[1]), cell(rt, r, c[2])) *
                        1e-3);
      world.emplace_back(Eigen::Vector3d(cell(rt, r, c[3]), cell(rt, r, c[4]), cell(rt, r, c[5])) *
                         1e-3);
    }
    try {
      start = cal::registerBaseFrame(base, world);
    } catch (const Error& e) {
      throw Error(a.registration + ": " + e.what());
    }
    start_from = "registration";
  } else {
    const std::vector<Eigen::Vector3d> predicted =
        cal::predictPoints(model, data, cal::BaseFrame{});
    std::vector<Eigen::Vector3d> measured;
    for (const cal::ShapeMeasurement& m : data) measured.push_back(m.measured);
    try {
      start = cal::registerBaseFrame(predicted, measured);
    } catch (const Error& e) {
      throw Error(a.data + ": start frame from the nominal model's points: " + e.what());
    }
    start_from = "nominal_model_points";
  }
  const cal::ShapeFitResult torsion =
      cal::fitShape(spec, kinematics::TorsionModel::Transmission, data, start, o);
  const cal::ShapeFitResult rigid =
      cal::fitShape(spec, kinematics::TorsionModel::Rigid, data, start, o);
  if (a.json) {
    emit({{"command", "calibrate shape"},
          {"robot", a.robot},
          {"data", a.data},
          {"points", data.size()},
          {"start_frame_from", start_from},
          {"rotation_radius", o.rotation_radius},
          {"status", cal::toString(torsion.status)},
          {"message", torsion.message},
          {"torsion", fitJson(torsion)},
          {"torsionless", fitJson(rigid)},
          {"units",
           {{"b1", "1/m"},
            {"b2", "1"},
            {"B", "1"},
            {"rotation_vector", "rad"},
            {"rotation_radius", "rad"}}}});
  } else {
    for (const cal::ShapeFitResult* r : {&torsion, &rigid}) {
      std::cout << (r == &torsion ? "torsion model" : "torsionless model") << ": "
                << cal::toString(r->status) << (r->message.empty() ? "" : ": ") << r->message
                << "\n ";
      for (std::size_t k = 0; k < r->parameter_names.size(); ++k) {
        std::cout << " " << r->parameter_names[k] << " " << fmt(r->start_parameters[k]) << " -> "
                  << fmt(r->fitted_parameters[k]);
        if (k < r->standard_errors.size()) {
          std::cout << " (se " << fmt(r->standard_errors[k]) << ", 95% CI [" << fmt(r->ci95[k][0])
                    << ", " << fmt(r->ci95[k][1]) << "])";
        }
      }
      if (!r->intervals_valid) {
        std::cout << "\n  intervals not valid: "
                  << (r->rotation_at_bound              ? "the rotation is at its bound"
                      : r->status != cal::FitStatus::Ok ? "the fit is not ok"
                                                        : "no degrees of freedom");
      }
      std::cout << "\n  tip error mean " << fmt(r->mean_tip_error_before * 1e3) << " -> "
                << fmt(r->mean_tip_error_after * 1e3) << " mm, max "
                << fmt(r->max_tip_error_before * 1e3) << " -> " << fmt(r->max_tip_error_after * 1e3)
                << " mm\n";
    }
  }
  return fitExit(torsion.status);
}

}  // namespace

void registerCalibrateCommands(CLI::App& app, Action& action) {
  const char* kJsonHelp = "print one JSON object on stdout instead of text";
  {
    auto args = std::make_shared<ParametersArgs>();
    CLI::App* sub = app.add_subcommand(
        "parameters",
        "b1 (1/m), b2, beta (1/m) and B = k1/k2 of a tube pair from the robot file's geometry and "
        "material, with standard deviations propagated to first order (Q_b = J Q_x J^T) from its "
        "tolerances (a tolerance is a 2-sigma bound: sd = tolerance / 2).");
    sub->footer(calibrateFooter());
    sub->add_option("--robot", args->robot, "robot file (YAML)")->required();
    sub->add_option("--tubes", args->tubes,
                    "the pair a,b (names or numbers from 1, outer first; default for 2 tubes)");
    sub->add_flag("--json", args->json, kJsonHelp);
    sub->callback([args, &action] { action = [args] { return runParameters(*args); }; });
  }
  CLI::App* cal = app.add_subcommand("calibrate", "The seed's two calibrations.");
  cal->require_subcommand(1);
  cal->footer(calibrateFooter());
  {
    auto args = std::make_shared<BifurcationArgs>();
    CLI::App* sub = cal->add_subcommand(
        "bifurcation",
        "Fit beta (1/m) to measured snaps: a CSV with header overlap_mm,angle_deg (curved overlap "
        "length, relative input rotation at the snap, above 180 degrees). Nonlinear least "
        "squares with a Student-t confidence interval (nlinfit + nlparci).");
    sub->footer(calibrateFooter());
    sub->add_option("--data", args->data, "measurements (CSV)")->required();
    sub->add_option("--confidence", args->confidence,
                    "confidence level of beta_ci95 (default 0.95)");
    sub->add_flag("--json", args->json, kJsonHelp);
    sub->callback([args, &action] { action = [args] { return runCalibrateBifurcation(*args); }; });
  }
  {
    auto args = std::make_shared<ShapeArgs>();
    CLI::App* sub = cal->add_subcommand(
        "shape",
        "Fit b1, b2 and the base frame (position, rotation vector) to measured points, minimising "
        "the sum of distances; the torsionless model (B) is fitted the same way for comparison. "
        "CSV header: kind,arc_mm,p1_mm,a1_deg,p2_mm,a2_deg,x_mm,y_mm,z_mm (kind tip|outer_end|"
        "fiducial; arc_mm for fiducials; joint values as on the command line but in mm; points "
        "in the world frame, mm).");
    sub->footer(calibrateFooter());
    sub->add_option("--robot", args->robot, "robot file (YAML), two tubes")->required();
    sub->add_option("--data", args->data, "measured points (CSV)")->required();
    sub->add_option("--registration", args->registration,
                    "known points for the start frame (CSV base_x_mm,base_y_mm,base_z_mm,x_mm,"
                    "y_mm,z_mm; default: register the nominal model's points)");
    sub->add_option("--rotation-radius", args->rotation_radius,
                    "bound on the base rotation's change from its start (deg; default 20 = 0.349 "
                    "rad)");
    sub->add_flag("--json", args->json, kJsonHelp);
    sub->callback([args, &action] { action = [args] { return runCalibrateShape(*args); }; });
  }
}

}  // namespace cannula::cli
