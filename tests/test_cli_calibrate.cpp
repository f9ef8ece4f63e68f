// `cannula parameters` and `cannula calibrate bifurcation|shape`: synthetic data with
// known answers, and bad data refused with a message and a non-zero exit.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include "cannula/constants.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics.hpp"
#include "cli_runner.hpp"

namespace {

using cannula::test::CliTest;
using namespace cannula::kinematics;

using cannula::kPi;
const std::string kSeed =
    std::string(CANNULA_SOURCE_DIR) + "/environments/robots/seed_prototype.yaml";

/// The seed prototype with the seed's tolerances (docs/model.md section 7, as 2-sigma bounds).
/// The shipped seed file without its (assumed) `tolerances:` lines.
std::string seedWithoutTolerances() {
  std::istringstream in(cannula::test::readWholeFile(kSeed));
  std::string y, line;
  while (std::getline(in, line)) {
    if (line.find("tolerances:") == std::string::npos) y += line + "\n";
  }
  return y;
}

std::string seedWithTolerances() {
  std::string y = seedWithoutTolerances();
  const std::string tol1 =
      "    tolerances: {outer_diameter: 0.0254, inner_diameter: 0.0254, youngs_modulus: 17.0e9, "
      "poisson_ratio: 0.125, transmission_length: 1.0, curvature: 0.00099}\n";
  const std::string tol2 =
      "    tolerances: {outer_diameter: 0.0254, youngs_modulus: 17.0e9, poisson_ratio: 0.125, "
      "transmission_length: 1.0, curvature: 0.00138}\n";
  std::size_t at = y.find("    sections:");
  y.insert(at, tol1);
  at = y.find("    sections:", at + tol1.size() + 5);
  y.insert(at, tol2);
  return y;
}

TEST_F(CliTest, ParametersNamesTheTubePairItRefuses) {
  const std::string three =
      std::string(CANNULA_SOURCE_DIR) + "/environments/robots/three_tube.yaml";
  // By number (from 1) or by name, outer first.
  const nlohmann::json j = runJson({"parameters", "--robot", three, "--tubes", "1,middle"});
  EXPECT_EQ(j["tubes"], nlohmann::json::array({"outer", "middle"}));
  auto r = run({"parameters", "--robot", three, "--tubes", "2,2"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("expected two different tubes, got tube 2 ('middle') twice"),
            std::string::npos)
      << r.err;
  r = run({"parameters", "--robot", three, "--tubes", "3,1"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("expected the outer tube first"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("try '1,3'"), std::string::npos) << r.err;
  r = run({"parameters", "--robot", three, "--tubes", "0,1"});
  EXPECT_NE(r.err.find("a number from 1 to 3, got '0'"), std::string::npos) << r.err;
}

TEST_F(CliTest, ParametersWithTolerances) {
  const auto robot = write("seed.yaml", seedWithTolerances());
  const nlohmann::json j = runJson({"parameters", "--robot", robot.string()});
  EXPECT_EQ(j["status"], "ok");
  for (const char* k : {"b1", "b2", "beta", "B"}) {
    ASSERT_TRUE(j.contains(k)) << k;
    EXPECT_TRUE(j[k]["nominal"].is_number());
    EXPECT_GT(j[k]["sd"].get<double>(), 0.0) << k;
  }
  const double b1 = j["b1"]["nominal"], b2 = j["b2"]["nominal"], beta = j["beta"]["nominal"];
  EXPECT_NEAR(beta, -b1 * (1 + b2), 1e-12 * std::abs(beta));
  // The closed form of the kinematics core (beta = -lambda / l).
  const RobotModel model = cannula::io::loadRobot(kSeed);
  TubeVector ends(2);
  ends << 0.0923, 0.095;
  const TwoTubeBifurcation bif = twoTubeBifurcation(model, model.configurationFromExtensions(ends));
  EXPECT_NEAR(beta, bif.beta, 1e-9 * std::abs(beta));
  // Without tolerances: sd 0; and the file still loads for every other command.
  const auto bare = write("bare.yaml", seedWithoutTolerances());
  const nlohmann::json k = runJson({"parameters", "--robot", bare.string()});
  EXPECT_EQ(k["b1"]["sd"].get<double>(), 0.0);
  EXPECT_NEAR(k["b1"]["nominal"].get<double>(), b1, 1e-12 * b1);
  EXPECT_NO_THROW(cannula::io::loadRobot(robot.string()));
  // The shipped file carries (assumed) tolerances: non-zero sd, the same nominal values.
  const nlohmann::json shipped = runJson({"parameters", "--robot", kSeed});
  for (const char* q : {"b1", "b2", "beta", "B"}) {
    EXPECT_GT(shipped[q]["sd"].get<double>(), 0.0) << q;
    EXPECT_NEAR(shipped[q]["nominal"].get<double>(), j[q]["nominal"].get<double>(),
                1e-12 * std::abs(j[q]["nominal"].get<double>()))
        << q;
  }
}

TEST_F(CliTest, ParametersRefusesBadTolerances) {
  std::string y = seedWithTolerances();
  y.replace(y.find("curvature: 0.00099"), 18, "curvature: -0.1");
  const auto robot = write("bad.yaml", y);
  const auto r = run({"parameters", "--robot", robot.string(), "--json"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("tubes[0].tolerances.curvature"), std::string::npos) << r.err;
}

double snapAngleDeg(double beta, double overlap_m) {
  const double lambda = -beta * overlap_m;
  return (std::acos(-1.0 / lambda) + std::sqrt(lambda * lambda - 1.0)) * 180.0 / kPi;
}

TEST_F(CliTest, CalibrateBifurcationRecoversBeta) {
  const double beta = -33.6898799553526;
  std::ostringstream csv;
  csv.precision(17);
  csv << "overlap_mm,angle_deg\n";
  for (int k = 0; k < 8; ++k) {
    const double l = 0.045 + 0.006 * k;
    csv << l * 1e3 << "," << snapAngleDeg(beta, l) + (k % 2 ? 1.5 : -1.5) << "\n";
  }
  const auto data = write("snaps.csv", csv.str());
  const nlohmann::json j = runJson({"calibrate", "bifurcation", "--data", data.string()});
  EXPECT_EQ(j["status"], "ok");
  const double fitted = j["beta"];
  EXPECT_NEAR(fitted, beta, 0.02 * std::abs(beta));
  EXPECT_LT(j["beta_ci95"][0].get<double>(), beta);
  EXPECT_GT(j["beta_ci95"][1].get<double>(), beta);
  EXPECT_GT(j["beta_se"].get<double>(), 0.0);
  EXPECT_NEAR(j["cessation_overlap"].get<double>(), 1.0 / std::abs(fitted), 1e-12);
  EXPECT_EQ(j["residuals_deg"].size(), 8u);
  // Plausible data with scatter: no warning, no outlier.
  EXPECT_FALSE(j.contains("warnings")) << j.dump();
  EXPECT_TRUE(j["outliers"].empty()) << j.dump();
  EXPECT_EQ(j["studentized_residuals"].size(), 8u);
}

TEST_F(CliTest, CalibrateBifurcationWarnsOfOutliersAndUnitSlipsByLine) {
  const double beta = -33.6898799553526;
  // The measurements of CalibrateBifurcationRecoversBeta, rounded to a tenth of a degree as a
  // person writes them, with one typed ten times too large (line 5, a comment on line 2).
  std::ostringstream csv;
  csv << "overlap_mm,angle_deg\n# bench 2\n";
  for (int k = 0; k < 8; ++k) {
    const double l = 0.045 + 0.006 * k;
    const double angle = std::round(10 * (snapAngleDeg(beta, l) + (k % 2 ? 1.5 : -1.5))) / 10;
    csv << l * 1e3 << "," << (k == 2 ? 10 * angle : angle) << "\n";
  }
  const auto data = write("slip.csv", csv.str());
  const auto r = run({"calibrate", "bifurcation", "--data", data.string(), "--json"});
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["outliers"].size(), 1u) << j.dump();
  EXPECT_EQ(j["outliers"][0]["line"], 5);
  EXPECT_GT(std::abs(j["outliers"][0]["studentized_residual"].get<double>()),
            j["outlier_threshold"].get<double>());
  EXPECT_NE(r.err.find("slip.csv: line 5: an outlier"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("line 5: relative rotation"), std::string::npos) << r.err;  // > 720 deg
  ASSERT_TRUE(j.contains("warnings"));
  EXPECT_EQ(j["warnings"].size(), 2u) << j.dump();
  // The same file in metres under overlap_mm: every line warned of (lines 2 to 9).
  std::ostringstream metres;
  metres.precision(17);
  metres << "overlap_mm,angle_deg\n";
  for (int k = 0; k < 8; ++k) {
    const double l = 0.045 + 0.006 * k;
    metres << l << "," << snapAngleDeg(beta, l) + (k % 2 ? 1.5 : -1.5) << "\n";
  }
  const auto m = run({"calibrate", "bifurcation", "--data", write("m.csv", metres.str()).string()});
  EXPECT_EQ(m.code, 0) << m.err;
  for (int line = 2; line <= 9; ++line) {
    EXPECT_NE(m.err.find("line " + std::to_string(line) + ": overlap"), std::string::npos)
        << line << m.err;
  }
  // Three identical rows: the fit is exact and its interval has no width from the data.
  const auto same =
      run({"calibrate", "bifurcation", "--data",
           write("same.csv", "overlap_mm,angle_deg\n60,250\n60,250\n60,250\n").string(), "--json"});
  EXPECT_EQ(same.code, 0) << same.err;
  EXPECT_NE(same.err.find("same.csv: the residuals are all below"), std::string::npos) << same.err;
  EXPECT_NE(same.err.find("the same overlap, 60 mm"), std::string::npos) << same.err;
}

TEST_F(CliTest, CalibrateBifurcationRefusesBadData) {
  const auto run_csv = [&](const std::string& name, const std::string& text) {
    return run({"calibrate", "bifurcation", "--data", write(name, text).string(), "--json"});
  };
  auto r = run_csv("few.csv", "overlap_mm,angle_deg\n60,250\n");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("at least 2"), std::string::npos) << r.err;
  r = run_csv("nan.csv", "overlap_mm,angle_deg\n60,250\n70,nan\n");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("line 3"), std::string::npos) << r.err;
  r = run_csv("low.csv", "overlap_mm,angle_deg\n60,250\n70,179\n");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("above 180"), std::string::npos) << r.err;
  r = run_csv("header.csv", "overlap,angle\n60,250\n70,260\n");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("overlap_mm"), std::string::npos) << r.err;
  // Ill-conditioned: only one measurement can snap at the fitted beta.
  r = run_csv("ill.csv", "overlap_mm,angle_deg\n200,182\n10,181\n11,181\n");
  EXPECT_EQ(r.code, 9) << r.err << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.out)["status"], "ill_conditioned");
  // Two snapping measurements, one of them absurd: ill-conditioned, and the message does not
  // claim that fewer than two can snap.
  r = run_csv("absurd.csv", "overlap_mm,angle_deg\n40,1e300\n50,200\n");
  EXPECT_EQ(r.code, 9) << r.err << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["status"], "ill_conditioned");
  EXPECT_EQ(j["message"].get<std::string>().find("at least 2"), std::string::npos) << j.dump();
  EXPECT_TRUE(j["beta_se"].is_null()) << j.dump();
  r = run({"calibrate", "bifurcation", "--data", (dir_ / "absurd.csv").string()});
  EXPECT_NE(r.out.find("se and CI undetermined"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("nan"), std::string::npos) << r.out;
}

TEST_F(CliTest, CalibrateShapeOnSyntheticTips) {
  // Points of the nominal seed prototype, in a world frame shifted by (10, -5, 30) mm: the fit
  // recovers the nominal b1, b2 and the shift.
  const RobotModel model = cannula::io::loadRobot(kSeed);
  KinematicsData data(model);
  std::ostringstream csv;
  csv.precision(17);
  csv << "kind,arc_mm,p1_mm,a1_deg,p2_mm,a2_deg,x_mm,y_mm,z_mm\n";
  const double ends[][2] = {{100, 110}, {140, 180}, {150, 200}, {170, 220}, {180, 190}, {120, 205}};
  const double rot[][2] = {{0, 0}, {0, 60}, {30, 150}, {-40, 120}, {90, -30}, {10, 200}};
  const Eigen::Vector3d shift(10, -5, 30);
  for (int c = 0; c < 6; ++c) {
    TubeVector e(2);
    e << ends[c][0] * 1e-3, ends[c][1] * 1e-3;
    Configuration q = model.configurationFromExtensions(e);
    q.rotation << rot[c][0] * kPi / 180, rot[c][1] * kPi / 180;
    const PathResult path = turnFromRest(model, q);
    ASSERT_EQ(path.status, PathStatus::Completed);
    data.psi = path.final_psi;
    data.has_solution = true;
    const FkResult fk = forwardKinematics(model, data, q);
    const Eigen::Vector3d tip = fk.tip.translation() * 1e3 + shift;
    const Eigen::Vector3d fid = Eigen::Vector3d(0, 0, 20) + shift;  // straight part, s = 20 mm
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector3d& p = k == 0 ? tip : fid;
      csv << (k == 0 ? "tip," : "fiducial,20") << "," << q.translation[0] * 1e3 << "," << rot[c][0]
          << "," << q.translation[1] * 1e3 << "," << rot[c][1] << "," << p.x() << "," << p.y()
          << "," << p.z() << "\n";
    }
  }
  const auto file = write("shape.csv", csv.str());
  const nlohmann::json p = runJson({"parameters", "--robot", kSeed});
  const nlohmann::json j =
      runJson({"calibrate", "shape", "--robot", kSeed, "--data", file.string()});
  EXPECT_EQ(j["status"], "ok") << j.dump();
  EXPECT_FALSE(j.contains("warnings")) << j["warnings"].dump();
  {
    // The same points written in metres under the mm header, and a copied row: warned of.
    std::istringstream in(csv.str());
    std::string line, metres, copied;
    std::vector<std::string> rows;
    std::getline(in, line);
    metres = copied = line + "\n";
    while (std::getline(in, line)) {
      rows.push_back(line);
      std::vector<std::string> cells;
      std::stringstream cs(line);
      for (std::string c; std::getline(cs, c, ',');) cells.push_back(c);
      for (std::size_t k = cells.size() - 3; k < cells.size(); ++k)
        cells[k] = std::to_string(std::stod(cells[k]) * 1e-3);
      for (std::size_t k = 0; k < cells.size(); ++k) metres += (k ? "," : "") + cells[k];
      metres += "\n";
    }
    for (std::size_t r = 0; r < rows.size(); ++r) copied += rows[r] + "\n";
    copied += rows[2] + "\n";
    // Whatever the fit makes of them (its status and exit code are the fit's).
    const auto mr = run({"calibrate", "shape", "--robot", kSeed, "--data",
                         write("metres.csv", metres).string(), "--json"});
    const nlohmann::json m = nlohmann::json::parse(mr.out);
    ASSERT_TRUE(m.contains("warnings")) << m.dump();
    ASSERT_EQ(m["warnings"].size(), 1u) << m["warnings"].dump();
    EXPECT_NE(m["warnings"][0].get<std::string>().find(
                  "points in another length unit than the header's mm?"),
              std::string::npos)
        << m["warnings"].dump();
    const nlohmann::json c = runJson(
        {"calibrate", "shape", "--robot", kSeed, "--data", write("copied.csv", copied).string()});
    ASSERT_TRUE(c.contains("warnings")) << c.dump();
    ASSERT_EQ(c["warnings"].size(), 1u) << c["warnings"].dump();
    EXPECT_NE(c["warnings"][0].get<std::string>().find("row " + std::to_string(rows.size() + 1) +
                                                       " repeats row 3 exactly"),
              std::string::npos)
        << c["warnings"].dump();
  }
  const double b1 = p["b1"]["nominal"], b2 = p["b2"]["nominal"];
  EXPECT_NEAR(j["torsion"]["parameters"]["b1"]["fitted"].get<double>(), b1, 1e-5 * b1);
  EXPECT_NEAR(j["torsion"]["parameters"]["b2"]["fitted"].get<double>(), b2, 1e-5 * b2);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(j["torsion"]["fitted_frame"]["position_mm"][i].get<double>(), shift[i], 1e-5);
  }
  EXPECT_LT(j["torsion"]["tip_error_mm"]["max_after"].get<double>(), 1e-5);
  EXPECT_TRUE(j["torsionless"]["parameters"].contains("B"));
  // Uncertainty. The tips are exact but the fiducials, written at (0, 0, 20) mm, are not quite
  // where the model puts the backbone at 20 mm (the sum of distances leaves them ~0.09 mm off):
  // the se is small but not zero, and the interval holds the value and the true one.
  for (const char* q : {"b1", "b2"}) {
    const nlohmann::json& e = j["torsion"][q];
    ASSERT_TRUE(e.contains("value") && e.contains("se") && e.contains("ci95")) << j.dump();
    const double v = e["value"], truth = p[q]["nominal"];
    EXPECT_NEAR(v, j["torsion"]["parameters"][q]["fitted"].get<double>(), 1e-12 * v);
    EXPECT_GT(e["se"].get<double>(), 0.0);
    EXPECT_LT(e["se"].get<double>(), 0.05 * v) << j["torsion"].dump();
    ASSERT_EQ(e["ci95"].size(), 2u);
    EXPECT_LT(e["ci95"][0].get<double>(), truth);
    EXPECT_GT(e["ci95"][1].get<double>(), truth);
  }
  EXPECT_TRUE(j["torsionless"]["B"].contains("se"));
  EXPECT_EQ(j["torsion"]["intervals_valid"], true);
  EXPECT_TRUE(j["torsion"]["frame_uncertainty"]["position_mm"].contains("se"));
  EXPECT_TRUE(j["torsion"].contains("degrees_of_freedom"));
  EXPECT_GT(j["torsionless"]["tip_error_mm"]["mean_after"].get<double>(),
            j["torsion"]["tip_error_mm"]["mean_after"].get<double>());

  // A Cosserat robot: refused (the fit is of the transmission and rigid models), not fitted
  // silently under another model.
  const auto cosserat =
      run({"calibrate", "shape", "--robot",
           std::string(CANNULA_SOURCE_DIR) + "/environments/robots/seed_prototype_cosserat.yaml",
           "--data", file.string()});
  EXPECT_EQ(cosserat.code, 2) << cosserat.out;
  EXPECT_NE(cosserat.err.find("torsion: cosserat"), std::string::npos) << cosserat.err;
  EXPECT_TRUE(cosserat.out.empty()) << cosserat.out;

  // Bad data: an unknown kind, NaN, too few points.
  auto r = run({"calibrate", "shape", "--robot", kSeed, "--data",
                write("bad.csv",
                      "kind,arc_mm,p1_mm,a1_deg,p2_mm,a2_deg,x_mm,y_mm,z_mm\n"
                      "top,,-50,0,-150,0,0,0,100\n")
                    .string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("kind"), std::string::npos) << r.err;
  r = run({"calibrate", "shape", "--robot", kSeed, "--data",
           write("nan.csv",
                 "kind,arc_mm,p1_mm,a1_deg,p2_mm,a2_deg,x_mm,y_mm,z_mm\n"
                 "tip,,-50,0,-150,0,nan,0,100\n")
               .string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("line 2"), std::string::npos) << r.err;
  r = run({"calibrate", "shape", "--robot", kSeed, "--data",
           write("few.csv",
                 "kind,arc_mm,p1_mm,a1_deg,p2_mm,a2_deg,x_mm,y_mm,z_mm\n"
                 "tip,,-50,0,-150,0,0,0,100\n")
               .string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("at least 3"), std::string::npos) << r.err;
  // A row outside the joint limits is named in the file's units and numbering (mm, degrees,
  // the tube of its a2 column as tube 2), not in SI and from 0.
  r = run({"calibrate", "shape", "--robot", kSeed, "--data",
           write("limits.csv",
                 "kind,arc_mm,p1_mm,a1_deg,p2_mm,a2_deg,x_mm,y_mm,z_mm\n"
                 "tip,,-50,0,-150,5000,0,0,100\n")
               .string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("tube 2 ('wire') rotation 5000 deg"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("[-1080, 1080] deg"), std::string::npos) << r.err;
}

TEST_F(CliTest, EachFitsHelpListsTheInvalidInputOfThatFit) {
  // Only the bifurcation fit takes angles (snaps above 180 degrees); the shape fit takes tips.
  const auto bifurcation = run({"calibrate", "bifurcation", "--help"});
  const auto shape = run({"calibrate", "shape", "--help"});
  ASSERT_EQ(bifurcation.code, 0);
  ASSERT_EQ(shape.code, 0);
  EXPECT_NE(bifurcation.out.find("angles at or below 180 degrees"), std::string::npos)
      << bifurcation.out;
  EXPECT_EQ(shape.out.find("180 degrees"), std::string::npos) << shape.out;
  EXPECT_NE(shape.out.find("2 invalid input (bad or too few data"), std::string::npos) << shape.out;
}

}  // namespace
