// planning::trajectoryView / stateView (viewer.hpp): the library's refusals, the point bound,
// names that could end the page's script, and a scene without obstacles.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "cannula/environment/scene.hpp"
#include "cannula/error.hpp"
#include "cannula/io/robot_file.hpp"
#include "cannula/kinematics/stability.hpp"
#include "cannula/planning/viewer.hpp"

namespace {

using namespace cannula;
using json = nlohmann::json;

const std::string kRobot = std::string(CANNULA_SOURCE_DIR) + "/environments/robots/three_tube.yaml";

/// The page's data (the JSON in <script id="cannula-data">, "<\/" back to "</").
json pageData(const std::string& page) {
  const std::string open = "<script id=\"cannula-data\" type=\"application/json\">";
  const std::size_t begin = page.find(open) + open.size();
  const std::size_t end = page.find("</script>", begin);
  std::string text = page.substr(begin, end - begin);
  for (std::size_t at; (at = text.find("<\\/")) != std::string::npos;) text.erase(at + 1, 1);
  return json::parse(text);
}

/// A scene of the three-tube robot with no environment, the robot renamed.
environment::Scene bareScene(const std::string& name) {
  io::SceneSpec spec;
  spec.source = "test scene";
  spec.length_unit = "mm";
  std::ifstream in(kRobot);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  kinematics::RobotSpec robot = io::parseRobotSpec(text, kRobot);
  robot.name = name;
  robot.tubes[0].name = name;
  spec.robot = robot;
  return environment::Scene(spec);
}

kinematics::Configuration extended() {
  kinematics::Configuration q;
  q.translation = kinematics::TubeVector(3);
  q.translation << -0.12, -0.16, -0.2;
  q.rotation = kinematics::TubeVector::Zero(3);
  return q;
}

TEST(Viewer, ThePointBoundIsTheLongestTubeOverTheSpacing) {
  const kinematics::RobotModel model = io::loadRobot(kRobot);
  double longest = 0.0;
  for (int i = 0; i < model.tubeCount(); ++i) longest = std::max(longest, model.tube(i).length);
  EXPECT_DOUBLE_EQ(planning::viewPointBound(model, 10, 1e-3), 10 * (longest / 1e-3 + 2));
  EXPECT_THROW(planning::viewPointBound(model, 10, 0.0), Error);
  EXPECT_THROW(planning::viewPointBound(model, 10, NAN), Error);
}

TEST(Viewer, NamesThatCouldEndTheScriptSurviveAndNoObstacleMeansInfiniteClearance) {
  // "</script>" would end the data's element; after "<!--<script" the HTML parser would not
  // end it at its own "</script>" either.
  const std::string name = "x</script><script>alert(1)</script><!--<script>";
  const environment::Scene scene = bareScene(name);
  const kinematics::RobotModel& model = scene.robot();
  kinematics::KinematicsData data(model);
  const kinematics::Configuration q = extended();
  const kinematics::FkResult fk = kinematics::forwardKinematicsFromRest(model, data, q);
  ASSERT_EQ(fk.status, kinematics::FkStatus::Ok);
  planning::ViewOptions options;
  options.title = name;
  const planning::ViewPage page = planning::stateView(scene, q, data, fk.stability_margin, options);
  // The data holds no '<' at all: the only "</script>" after its start is its own end.
  EXPECT_EQ(page.html.find(name), std::string::npos);
  EXPECT_EQ(page.html.find("<!--<script"), std::string::npos);
  const json d = pageData(page.html);
  EXPECT_EQ(d["robot"]["name"], name);
  EXPECT_EQ(d["robot"]["tubes"][0]["name"], name);
  EXPECT_EQ(d["title"], name);
  EXPECT_TRUE(d["meshes"].empty());
  EXPECT_EQ(page.states, 1u);
  EXPECT_EQ(page.triangles, 0u);
  EXPECT_TRUE(std::isinf(page.min_clearance));
  EXPECT_DOUBLE_EQ(page.min_margin, fk.stability_margin);
}

TEST(Viewer, RefusesWhatItCannotShow) {
  const environment::Scene scene = bareScene("three-tube");
  const kinematics::RobotModel& model = scene.robot();
  kinematics::KinematicsData data(model);
  const kinematics::Configuration q = extended();
  ASSERT_EQ(kinematics::forwardKinematicsFromRest(model, data, q).status, kinematics::FkStatus::Ok);
  const auto refused = [&](const planning::ViewOptions& o, const std::string& says) {
    try {
      planning::stateView(scene, q, data, 1.0, o);
      ADD_FAILURE() << "accepted, expected: " << says;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  planning::ViewOptions o;
  o.backbone_spacing = 0.0;
  refused(o, "backbone_spacing");
  o.backbone_spacing = 1e-9;  // 3e8 points for one state
  refused(o, "more than");
  o.backbone_spacing = 3e-7;  // 1e6 points for one state: sampleBackbone's own limit
  refused(o, "per state");
  o = {};
  o.view_direction = Eigen::Vector3d::Zero();
  refused(o, "view_direction");
  EXPECT_THROW(planning::requireViewPath("view.png"), Error);
  EXPECT_THROW(planning::requireViewPath("/no/such/folder/view.html"), Error);
  EXPECT_NO_THROW(planning::requireViewPath("VIEW.HTM"));
  const auto refusedTrajectory = [&](const planning::Trajectory& t, const std::string& says) {
    try {
      planning::trajectoryView(scene, t);
      ADD_FAILURE() << "accepted, expected: " << says;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  // A trajectory of another robot (one good waypoint), and one without waypoints.
  planning::Waypoint w;
  w.q = q;
  w.psi = data.psi;
  planning::Trajectory t;
  t.robot_name = "another";
  t.joint_names = planning::jointNames(model);
  t.waypoints = {w};
  refusedTrajectory(t, "robot: expected 'three-tube'");
  t.robot_name = model.name();
  EXPECT_NO_THROW(planning::trajectoryView(scene, t));
  t.waypoints.clear();
  refusedTrajectory(t, "no waypoint");
  // A waypoint whose psi is far from any equilibrium the solver reaches is named.
  w.psi = kinematics::TubeVector::Constant(3, NAN);
  t.waypoints = {w};
  try {
    planning::trajectoryView(scene, t);
    ADD_FAILURE() << "a NaN psi was shown";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("waypoint 0"), std::string::npos) << e.what();
  }
}

}  // namespace
