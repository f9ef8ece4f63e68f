// `cannula view`: the page's data decoded and compared with the library's own forward
// kinematics, backbone sampling and scene check at each waypoint; refusals leave no file.
#include <gtest/gtest.h>
#include <openssl/evp.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <vector>

#include "cannula/environment/scene.hpp"
#include "cannula/kinematics/forward_kinematics.hpp"
#include "cannula/planning/trajectory.hpp"
#include "cli_runner.hpp"

namespace {

using cannula::test::CliTest;
using cannula::test::readWholeFile;
using json = nlohmann::json;
namespace fs = std::filesystem;
using namespace cannula;

const std::string kScene =
    std::string(CANNULA_SOURCE_DIR) + "/environments/airways/tortuous_tube.yaml";

class CliView : public CliTest {
 protected:
  /// The page's data: the JSON inside <script id="cannula-data">, with "<\/" back to "</".
  static json pageData(const std::string& page) {
    const std::string open = "<script id=\"cannula-data\" type=\"application/json\">";
    const std::size_t from = page.find(open);
    EXPECT_NE(from, std::string::npos);
    const std::size_t begin = from + open.size();
    const std::size_t end = page.find("</script>", begin);
    EXPECT_NE(end, std::string::npos);
    std::string text = page.substr(begin, end - begin);
    for (std::size_t at; (at = text.find("<\\/")) != std::string::npos;) text.erase(at + 1, 1);
    return json::parse(text);
  }
  /// Base64 to bytes (OpenSSL's decoder, independent of the writer's encoder call).
  static std::string bytes(const json& text) {
    const std::string s = text.get<std::string>();
    std::string out(s.size() / 4 * 3 + 3, '\0');
    const int n = EVP_DecodeBlock(reinterpret_cast<unsigned char*>(&out[0]),
                                  reinterpret_cast<const unsigned char*>(s.data()),
                                  static_cast<int>(s.size()));
    EXPECT_GE(n, 0);
    // EVP_DecodeBlock counts the padding's zero bytes.
    std::size_t pad = 0;
    for (std::size_t k = s.size(); k > 0 && s[k - 1] == '='; --k) ++pad;
    out.resize(static_cast<std::size_t>(n) - pad);
    return out;
  }
  /// Little-endian values of `text` (built from the bytes, whatever the host's order).
  template <typename T, typename Bits>
  static std::vector<T> values(const json& text) {
    const std::string b = bytes(text);
    EXPECT_EQ(b.size() % sizeof(T), 0u);
    std::vector<T> out(b.size() / sizeof(T));
    for (std::size_t k = 0; k < out.size(); ++k) {
      Bits bits = 0;
      for (std::size_t j = 0; j < sizeof(T); ++j)
        bits |= static_cast<Bits>(static_cast<unsigned char>(b[k * sizeof(T) + j])) << (8 * j);
      std::memcpy(&out[k], &bits, sizeof(T));
    }
    return out;
  }
  static std::vector<float> floats(const json& t) { return values<float, std::uint32_t>(t); }
  static std::vector<std::uint32_t> indices(const json& t) {
    return values<std::uint32_t, std::uint32_t>(t);
  }
  static std::vector<double> doubles(const json& t) { return values<double, std::uint64_t>(t); }

  std::string plan() const {
    const std::string traj = (dir_ / "traj.json").string();
    // Deterministic, so that a loaded machine cannot make the plan fail.
    const json planned = runJson(
        {"plan", "--scene", kScene, "--target", "0,0,22", "--iterations", "5000", "--out", traj});
    EXPECT_EQ(planned.value("status", ""), "solved") << planned.dump(2);
    return traj;
  }
};

TEST_F(CliView, ThePagesStatesAreTheWaypointsRecomputed) {
  const std::string traj = plan();
  const std::string page = (dir_ / "view.html").string();
  const json v =
      runJson({"view", "--scene", kScene, "--trajectory", traj, "--out", page, "--spacing", "2"});
  ASSERT_EQ(v.value("status", ""), "ok") << v.dump(2);
  const std::string html = readWholeFile(page);
  EXPECT_EQ(v["bytes"].get<std::size_t>(), html.size());
  // three.js is inlined: the page names no script or style to fetch.
  EXPECT_EQ(html.find("<script src"), std::string::npos);
  EXPECT_NE(html.find("REVISION"), std::string::npos);
  const json d = pageData(html);
  EXPECT_EQ(d["format"], "cannula-view");
  EXPECT_EQ(d["length_unit"], "mm");

  // Independently: the scene, the trajectory, and per waypoint FK from its psi, the backbone
  // sampled at 2 mm and the scene check at the planned capsule length.
  const environment::Scene scene = environment::Scene::load(kScene);
  const kinematics::RobotModel& model = scene.robot();
  const planning::Trajectory t = planning::readTrajectoryJson(traj);
  ASSERT_TRUE(t.record.has_value());
  const json& s = d["states"];
  const std::size_t count = t.waypoints.size();
  ASSERT_EQ(s["count"].get<std::size_t>(), count);
  EXPECT_EQ(v["states"].get<std::size_t>(), count);
  const std::vector<double> times = doubles(s["times"]);
  const std::vector<std::uint32_t> offsets = indices(s["offsets"]), ends = indices(s["ends"]);
  const std::vector<float> points = floats(s["points"]), clearance = floats(s["clearance"]),
                           margin = floats(s["margin"]), closest = floats(s["closest_robot"]);
  ASSERT_EQ(times.size(), count);
  ASSERT_EQ(offsets.size(), count + 1);
  ASSERT_EQ(ends.size(), count * 3);
  ASSERT_EQ(points.size(), 3u * offsets.back());
  ASSERT_EQ(clearance.size(), count);
  ASSERT_EQ(closest.size(), 3 * count);
  kinematics::KinematicsData data(model);
  environment::SceneChecker checker(scene, t.record->validity.max_capsule_length);
  for (std::size_t k = 0; k < count; ++k) {
    const planning::Waypoint& w = t.waypoints[k];
    EXPECT_EQ(times[k], w.time);
    data.psi = w.psi;
    data.has_solution = true;
    const kinematics::FkResult fk = kinematics::forwardKinematics(model, data, w.q);
    ASSERT_EQ(fk.status, kinematics::FkStatus::Ok);
    // Samples that round together (a tube ending where another does) are one point.
    std::vector<kinematics::BackbonePoint> b;
    for (const kinematics::BackbonePoint& f : kinematics::sampleBackbone(model, data, 2e-3))
      if (b.empty() || f.s - b.back().s > 1e-9) b.push_back(f);
    ASSERT_EQ(offsets[k + 1] - offsets[k], b.size()) << "waypoint " << k;
    for (std::size_t p = 0; p < b.size(); ++p) {
      const Eigen::Vector3d x = 1e3 * (scene.worldFromBase() * b[p].frame.translation());
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(points[3 * (offsets[k] + p) + c], x[c], 1e-4 * std::max(1.0, std::abs(x[c])));
    }
    // Tube i runs to its distal end q.translation[i] + length_i (a sample lies on it), and the
    // tubes telescope: each runs at least as far as the one around it.
    for (int i = 0; i < 3; ++i) {
      const std::uint32_t n = ends[3 * k + i];
      ASSERT_LE(n, b.size());
      const double end = w.q.translation[i] + model.tube(i).length;
      if (end > 1e-9) {
        ASSERT_GT(n, 0u);
        EXPECT_NEAR(b[n - 1].s, end, 1e-9) << "waypoint " << k << " tube " << i;
      } else {
        EXPECT_EQ(n, 0u);
      }
      if (i > 0) {
        EXPECT_GE(n, ends[3 * k + i - 1]);
      }
    }
    // The innermost tube is the tip (none is out at the fully retracted start).
    if (w.q.translation[2] + model.tube(2).length > 1e-9) {
      EXPECT_EQ(ends[3 * k + 2], b.size());
    }
    const environment::SceneCheck c = checker.check(data);
    EXPECT_NEAR(clearance[k], 1e3 * c.contact.clearance, 1e-5);
    EXPECT_NEAR(margin[k], fk.stability_margin, 1e-6);
    for (int j = 0; j < 3; ++j)
      EXPECT_NEAR(closest[3 * k + j], 1e3 * c.contact.point_on_robot[j], 1e-4);
  }
  // The target of the plan, in mm; the lumen's mesh whole.
  EXPECT_NEAR(d["target"]["position"][2].get<double>(), 22.0, 1e-9);
  EXPECT_NEAR(d["target"]["tolerance"].get<double>(), 1e3 * t.record->target.tolerance, 1e-9);
  ASSERT_EQ(d["meshes"].size(), 1u);
  EXPECT_EQ(d["meshes"][0]["role"], "lumen");
  const environment::TriangleMesh& wall = scene.walls()[0].mesh();
  EXPECT_EQ(floats(d["meshes"][0]["positions"]).size(), 3 * wall.vertices.size());
  const std::vector<std::uint32_t> tri = indices(d["meshes"][0]["indices"]);
  ASSERT_EQ(tri.size(), 3 * wall.triangles.size());
  EXPECT_EQ(tri[3 * 7 + 1], static_cast<std::uint32_t>(wall.triangles[7][1]));
  EXPECT_EQ(v["triangles"].get<std::size_t>(), wall.triangles.size());
  EXPECT_NEAR(d["robot"]["tubes"][0]["radius"].get<double>(),
              0.5e3 * model.tube(0).spec.outer_diameter, 1e-12);
}

TEST_F(CliView, OneConfigurationAndAnOctree) {
  // A scene with a box and an octree from points (voxels of 1 mm) and no lumen.
  {
    std::ofstream points(dir_ / "p.xyz");
    points << "# two voxels\n20.5 0.5 30.5\n21.5 0.5 30.5\n";
  }
  const std::string scene = (dir_ / "scene.yaml").string();
  {
    std::ofstream f(scene);
    f << "length_unit: mm\nrobot: " << CANNULA_SOURCE_DIR
      << "/environments/robots/three_tube.yaml\n"
      << "environment:\n"
      << "  - {type: box, size: [4, 4, 4], pose: {position: [-20, 0, 30]}, role: obstacle}\n"
      << "  - {type: octree, file: p.xyz, resolution: 1, role: obstacle}\n";
  }
  const std::string page = (dir_ / "one.html").string();
  const json v = runJson({"view", "--scene", scene, "--translation", "-120,-160,-200", "--rotation",
                          "0,90,0", "--out", page});
  ASSERT_EQ(v.value("status", ""), "ok") << v.dump(2);
  EXPECT_EQ(v["states"], 1);
  EXPECT_EQ(v["octree_leaves"], 2);
  const json d = pageData(readWholeFile(page));
  EXPECT_TRUE(d["target"].is_null());
  EXPECT_EQ(d["states"]["count"], 1);
  ASSERT_EQ(d["meshes"].size(), 1u);
  EXPECT_EQ(d["meshes"][0]["role"], "obstacle");
  EXPECT_EQ(d["meshes"][0]["triangles"], 12);  // a box
  const std::vector<float> centres = floats(d["octrees"][0]["centres"]);
  const std::vector<float> sizes = floats(d["octrees"][0]["sizes"]);
  ASSERT_EQ(sizes.size(), 2u);
  ASSERT_EQ(centres.size(), 6u);
  for (float s : sizes) EXPECT_NEAR(s, 1.0, 1e-6);
  // OctoMap's voxel centres of the two points, in mm (the tree frame is the world frame).
  EXPECT_NEAR(std::min(centres[0], centres[3]), 20.5, 1e-4);
  EXPECT_NEAR(std::max(centres[0], centres[3]), 21.5, 1e-4);
  EXPECT_NEAR(centres[2], 30.5, 1e-4);
  // The configuration was turned from rest, as check does: the same shape and clearance.
  const json c = runJson(
      {"check", "--scene", scene, "--translation", "-120,-160,-200", "--rotation", "0,90,0"});
  const std::vector<float> clearance = floats(d["states"]["clearance"]);
  ASSERT_EQ(clearance.size(), 1u);
  EXPECT_NEAR(clearance[0], c["clearance"].get<double>(), 1e-4);

  // The text output counts what the page draws: the box's triangles and the octree's leaves;
  // a scene of neither says it has no obstacles.
  const cannula::test::CliResult t = run({"view", "--scene", scene, "--translation",
                                          "-120,-160,-200", "--rotation", "0,90,0", "--out", page});
  EXPECT_NE(t.out.find(": 1 state, 12 triangles, 2 octree leaves; open it"), std::string::npos)
      << t.out;
  const std::string bare = (dir_ / "bare.yaml").string();
  std::ofstream(bare) << "length_unit: mm\nrobot: " << CANNULA_SOURCE_DIR
                      << "/environments/robots/three_tube.yaml\n";
  const cannula::test::CliResult b = run({"view", "--scene", bare, "--translation",
                                          "-120,-160,-200", "--rotation", "0,90,0", "--out", page});
  EXPECT_NE(b.out.find(": 1 state, no obstacles in the scene; open it"), std::string::npos)
      << b.out;
  // A direction of huge entries: normalised without overflowing to (0, 0, 0).
  const json h = runJson({"view", "--scene", bare, "--translation", "-120,-160,-200", "--rotation",
                          "0,90,0", "--out", page, "--view-direction", "1e308,1e308,-1e308"});
  ASSERT_EQ(h.value("status", ""), "ok") << h.dump(2);
  const json camera = pageData(readWholeFile(page))["camera_direction"];
  ASSERT_EQ(camera.size(), 3u);
  const double k = 1.0 / std::sqrt(3.0);
  EXPECT_NEAR(camera[0].get<double>(), k, 1e-12);
  EXPECT_NEAR(camera[1].get<double>(), k, 1e-12);
  EXPECT_NEAR(camera[2].get<double>(), -k, 1e-12);
}

TEST_F(CliView, RefusalsWriteNothing) {
  const std::string traj = plan();
  const std::string page = (dir_ / "view.html").string();
  {
    std::ofstream f(page);
    f << "old";
  }
  struct Case {
    std::vector<std::string> args;
    std::string says;
  };
  const std::vector<Case> cases = {
      {{"--trajectory", traj, "--out", (dir_ / "view.png").string()},
       "--out: " + (dir_ / "view.png").string() + ": expected a page name ending in .html or .htm"},
      {{"--trajectory", traj, "--out", (dir_ / ".html").string()},
       "expected a page name before the extension"},
      {{"--trajectory", traj, "--out", (dir_ / "no/such/view.html").string()}, "--out"},
      {{"--trajectory", traj, "--out", page, "--spacing", "0"}, "--spacing"},
      {{"--trajectory", traj, "--out", page, "--spacing", "1e-6"}, "backbone points"},
      {{"--trajectory", traj, "--out", page, "--view-direction", "0,0,0"}, "non-zero"},
      {{"--translation", "0,0", "--rotation", "0,0,0", "--out", page}, "--translation"},
      {{"--translation", "-60,-40,10", "--rotation", "0,0,0", "--out", page}, "limit"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> args = {"view", "--scene", kScene};
    args.insert(args.end(), c.args.begin(), c.args.end());
    const cannula::test::CliResult r = run(args);
    EXPECT_NE(r.code, 0) << c.says;
    EXPECT_NE((r.err + r.out).find(c.says), std::string::npos) << r.err << r.out;
    EXPECT_EQ(readWholeFile(page), "old") << c.says;
  }
  EXPECT_FALSE(fs::exists(dir_ / "view.png"));
  EXPECT_FALSE(fs::exists(dir_ / "no"));
  // A spacing refused for too many points says how many, above the limit in whole digits (not
  // rounded to the limit itself), and the spacing it suggests is accepted: for one state and for
  // the whole trajectory.
  for (const std::vector<std::string>& source :
       {std::vector<std::string>{"--translation", "0,0,0", "--rotation", "0,0,0"},
        std::vector<std::string>{"--trajectory", traj}}) {
    for (const char* spacing : {"0.0001", "0.001"}) {
      std::vector<std::string> args = {"view", "--scene",   kScene, "--out",
                                       page,   "--spacing", spacing};
      args.insert(args.end(), source.begin(), source.end());
      const cannula::test::CliResult r = run(args);
      // 0.0001 mm puts more than a million points on the robot's longest tube (over 100 mm):
      // refused for one state and for the trajectory. 0.001 mm may be within a bound.
      if (std::string(spacing) == "0.0001") {
        ASSERT_EQ(r.code, 2) << r.err;
      } else if (r.code == 0) {
        continue;
      }
      const std::regex said(
          R"(gives (\d+) [a-z ]+, more than the limit (\d+); give at least ([0-9.e+-]+) mm)");
      std::smatch m;
      ASSERT_TRUE(std::regex_search(r.err, m, said)) << r.err;
      EXPECT_GT(std::stod(m[1].str()), std::stod(m[2].str())) << r.err;
      args[6] = m[3].str();
      const cannula::test::CliResult ok = run(args);
      EXPECT_EQ(ok.code, 0) << r.err << "\n" << ok.err;
      ASSERT_TRUE(fs::exists(page));
      std::ofstream(page) << "old";
    }
  }
  // Without three.js: the message says what to install; the old page stays.
  ::setenv("CANNULA_THREE_JS_DIR", dir_.c_str(), 1);
  const cannula::test::CliResult r =
      run({"view", "--scene", kScene, "--trajectory", traj, "--out", page});
  ::unsetenv("CANNULA_THREE_JS_DIR");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("libjs-three"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("three.min.js"), std::string::npos) << r.err;
  EXPECT_EQ(readWholeFile(page), "old");
}

}  // namespace
