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
#include "cannula/calibration/measurement_files.hpp"
#include "cannula/calibration/parameters.hpp"
#include "cannula/calibration/shape_fit.hpp"
#include "cannula/error.hpp"
#include "cannula/io/csv.hpp"
#include "cannula/io/robot_file.hpp"
#include "cli_util.hpp"

namespace cannula::cli {

namespace {

using json = nlohmann::json;
namespace cal = cannula::calibration;

/// The exit codes of `calibrate` and its fits; `bad_data` lists what makes a fit's data invalid.
std::string calibrateFooter(const std::string& bad_data) {
  const std::string usage = "invalid input (" + bad_data + ", unreadable files)";
  return exitCodesText({{kExitOk},
                        {kExitUsage, usage.c_str()},
                        {kExitFitFailed,
                         "the fit is ill-conditioned or did not converge (the result is still "
                         "printed, with its status)"},
                        {kExitInternal}},
                       ", ");
}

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
  const std::vector<std::string> parts = io::splitCsvLine(text);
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
  if (idx[0] == idx[1]) {
    throw Error("--tubes: expected two different tubes, got tube " + std::to_string(idx[0] + 1) +
                " ('" + spec.tubes[static_cast<std::size_t>(idx[0])].name + "') twice in '" + text +
                "'");
  }
  if (idx[0] > idx[1]) {
    throw Error(
        "--tubes: expected the outer tube first (tubes are numbered from 1, outermost "
        "first), got '" +
        text + "': try '" + parts[1] + "," + parts[0] + "'");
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
          {"status", "ok"},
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
  const cal::SnapData snaps = cal::readSnapData(a.data);
  const std::vector<cal::SnapMeasurement>& data = snaps.measurements;
  cal::BifurcationFitOptions o;
  if (!a.confidence.empty()) {
    const Number c = parseFinite(a.confidence, "--confidence", "");
    if (!(c.value > 0.0 && c.value < 1.0)) {
      throw Error("--confidence: expected a number in (0, 1), got '" + c.text + "'");
    }
    o.confidence = c.value;
  }
  const cal::BifurcationFit f = cal::fitBifurcation(data, o);
  // Outliers, unit slips, data without scatter: warnings naming the file line (the fit names
  // measurements by index).
  std::vector<std::string> warnings;
  for (const cal::FitWarning& w : f.warnings) {
    warnings.push_back(
        (w.measurement >= 0
             ? a.data + ": line " +
                   std::to_string(snaps.lines[static_cast<std::size_t>(w.measurement)]) + ": "
             : a.data + ": ") +
        w.message);
  }
  warn(warnings);
  json residuals = json::array(), studentized = json::array(), no_snap = json::array(),
       outliers = json::array();
  for (double r : f.residuals) residuals.push_back(number(toDegrees(r)));
  for (double t : f.studentized_residuals) studentized.push_back(number(t));
  const auto row = [&](int k) {
    const std::size_t ks = static_cast<std::size_t>(k);
    return json{{"line", snaps.lines[ks]},
                {"overlap_mm", number(data[ks].overlap * 1e3)},
                {"angle_deg", number(toDegrees(data[ks].relative_rotation))}};
  };
  for (int k : f.no_snap) no_snap.push_back(row(k));
  for (int k : f.outliers) {
    json r = row(k);
    r["residual_deg"] = number(toDegrees(f.residuals[static_cast<std::size_t>(k)]));
    r["studentized_residual"] = number(f.studentized_residuals[static_cast<std::size_t>(k)]);
    outliers.push_back(r);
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
          {"studentized_residuals", studentized},
          {"outlier_threshold", number(f.outlier_threshold)},
          {"outliers", outliers},
          {"units", {{"beta", "1/m"}, {"cessation_overlap", "m"}}}});
  } else {
    std::cout << "status " << cal::toString(f.status) << (f.message.empty() ? "" : ": ")
              << f.message << "\nbeta = " << fmt(f.beta) << " 1/m, "
              << (std::isfinite(f.beta_se) ? "se " + fmt(f.beta_se) + ", CI [" + fmt(f.ci_low) +
                                                 ", " + fmt(f.ci_high) + "]"
                                           : std::string("se and CI undetermined"))
              << "\n"
              << "cessation overlap " << fmt(f.cessation_overlap * 1e3) << " mm, rms residual "
              << fmt(toDegrees(f.rms)) << " deg\n";
    for (const json& p : no_snap) {
      std::cout << "no snap possible at line " << p["line"] << " (overlap "
                << fmt(p["overlap_mm"].get<double>()) << " mm) for the fitted beta\n";
    }
    for (const json& p : outliers) {
      std::cout << "outlier at line " << p["line"] << " (overlap "
                << fmt(p["overlap_mm"].get<double>()) << " mm, angle "
                << fmt(p["angle_deg"].get<double>()) << " deg): studentized residual "
                << fmt(p["studentized_residual"].get<double>()) << ", threshold "
                << fmt(f.outlier_threshold) << "\n";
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
            {"parameters_at_bound", r.parameters_at_bound},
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

/// The measured points of the shape data (world frame, m), in its order.
std::vector<Eigen::Vector3d> measuredPoints(const std::vector<cal::ShapeMeasurement>& data) {
  std::vector<Eigen::Vector3d> out;
  for (const cal::ShapeMeasurement& m : data) out.push_back(m.measured);
  return out;
}

/// What the shape fit's status does not say, as warnings naming the file: a row repeating an
/// earlier one exactly (a copied row counts twice and narrows the intervals), and measured points
/// out of scale with the nominal model's (their RMS distance from their centroid 10 times the
/// model's predictions' or more, or a tenth or less: points in another length unit than the
/// header's mm, e.g. metres). `nominal`: the nominal model's predictions of the measurements in
/// its base frame (cal::predictPoints with the identity frame; the spread does not depend on
/// the frame). Rows are numbered from 1 after the header.
std::vector<std::string> shapeDataWarnings(const std::string& path,
                                           const std::vector<cal::ShapeMeasurement>& data,
                                           const std::vector<Eigen::Vector3d>& nominal_points) {
  std::vector<std::string> out;
  for (std::size_t k = 0; k < data.size(); ++k) {
    for (std::size_t j = 0; j < k; ++j) {
      const cal::ShapeMeasurement &a = data[j], &b = data[k];
      if (a.kind != b.kind || a.arc_length != b.arc_length || a.measured != b.measured ||
          a.q.translation != b.q.translation || a.q.rotation != b.q.rotation)
        continue;
      out.push_back(path + ": row " + std::to_string(k + 1) + " repeats row " +
                    std::to_string(j + 1) +
                    " exactly: a copied row counts twice and narrows the intervals");
      break;
    }
  }
  const auto spread = [](const std::vector<Eigen::Vector3d>& p) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& x : p) c += x;
    c /= static_cast<double>(p.size());
    double sum = 0.0;
    for (const Eigen::Vector3d& x : p) sum += (x - c).squaredNorm();
    return std::sqrt(sum / static_cast<double>(p.size()));
  };
  const double nominal = spread(nominal_points);
  const double seen = spread(measuredPoints(data));
  if (nominal > 0.0 && seen > 0.0 && (seen >= 10.0 * nominal || seen <= 0.1 * nominal)) {
    out.push_back(path + ": the measured points spread " + fmt(seen * 1e3) +
                  " mm about their centroid (RMS), the nominal model's for the same joint values " +
                  fmt(nominal * 1e3) + " mm: points in another length unit than the header's mm?");
  }
  return out;
}

int runCalibrateShape(const ShapeArgs& a) {
  const kinematics::RobotModel model = io::loadRobot(a.robot);
  try {
    cal::requireShapeCalibrationRobot(model);
  } catch (const Error& e) {
    throw Error(a.robot + ": " + e.what());
  }
  const std::vector<cal::ShapeMeasurement> data = cal::readShapeData(a.data, model);
  // The nominal model's points in its base frame, predicted once: for the warnings and, without
  // registration points, the start frame.
  std::vector<Eigen::Vector3d> nominal;
  try {
    nominal = cal::predictPoints(model, data, cal::BaseFrame{});
  } catch (const Error& e) {
    throw Error(a.data + ": the nominal model's points: " + e.what());
  }
  const std::vector<std::string> warnings = shapeDataWarnings(a.data, data, nominal);
  warn(warnings);
  cal::ShapeFitOptions o;
  if (!a.rotation_radius.empty()) {
    o.rotation_radius = toRadians(parsePositive(a.rotation_radius, "--rotation-radius").value);
  }
  // The start frame: a registration of known points, or of the nominal model's predictions.
  cal::BaseFrame start;
  std::string start_from;
  if (!a.registration.empty()) {
    std::vector<Eigen::Vector3d> base, world;
    cal::readRegistrationData(a.registration, base, world);
    try {
      start = cal::registerBaseFrame(base, world);
    } catch (const Error& e) {
      throw Error(a.registration + ": " + e.what());
    }
    start_from = "registration";
  } else {
    try {
      // cal::nominalStartFrame, with the points predicted above.
      start = cal::registerBaseFrame(nominal, measuredPoints(data));
    } catch (const Error& e) {
      throw Error(a.data + ": start frame from the nominal model's points: " + e.what());
    }
    start_from = "nominal_model_points";
  }
  const cal::ShapeCalibration c = cal::calibrateShape(model, data, start, start_from, o);
  const cal::ShapeFitResult& torsion = c.torsion;
  const cal::ShapeFitResult& rigid = c.torsionless;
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
                  << (r->parameters_at_bound            ? "a parameter is at its bound"
                      : r->rotation_at_bound            ? "the rotation is at its bound"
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
    sub->footer(exitCodesText({{kExitOk},
                               {kExitUsage, "invalid input (unreadable robot file, bad --tubes)"},
                               {kExitInternal}}));
    sub->add_option("--robot", args->robot, "robot file (YAML)")->required();
    sub->add_option("--tubes", args->tubes,
                    "the pair a,b (names or numbers from 1, outer first; default for 2 tubes)");
    sub->add_flag("--json", args->json, kJsonHelp);
    sub->callback([args, &action] { action = [args] { return runParameters(*args); }; });
  }
  CLI::App* cal = app.add_subcommand("calibrate", "The seed's two calibrations.");
  cal->require_subcommand(1);
  cal->footer(
      calibrateFooter("bad or too few data, NaN; for bifurcation angles at or below 180 degrees"));
  {
    auto args = std::make_shared<BifurcationArgs>();
    CLI::App* sub = cal->add_subcommand(
        "bifurcation",
        "Fit beta (1/m) to measured snaps: a CSV with header overlap_mm,angle_deg (curved overlap "
        "length, relative input rotation at the snap, above 180 degrees). Nonlinear least "
        "squares with a Student-t confidence interval (nlinfit + nlparci). Warnings (stderr and "
        "`warnings`; the fit and its status unchanged): outliers (studentized residual beyond a "
        "5 % Bonferroni threshold, listed in `outliers`), overlaps below 1 mm or above 2 m, angles "
        "above 720 degrees, and data without scatter (zero residuals, a single overlap).");
    sub->footer(calibrateFooter("bad or too few data, NaN, angles at or below 180 degrees"));
    sub->add_option("--data", args->data, "measurements (CSV)")->required();
    sub->add_option("--confidence", args->confidence,
                    "confidence level of the interval beta_ci95, in (0, 1) (default 0.95; the "
                    "key keeps its name at any level, and confidence gives the level)");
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
    sub->footer(calibrateFooter("bad or too few data, NaN"));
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
