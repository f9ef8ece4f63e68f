// The task-file reader (io::parseTaskFile, io::loadTaskFile): base poses re-orthonormalised
// within io::kRigidTransformTolerance and refused beyond it, units, ids, required fields, and
// the resolution of `mesh`.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "cannula/error.hpp"
#include "cannula/io/scene_file.hpp"
#include "cannula/io/task_file.hpp"

namespace {

using cannula::Error;
using cannula::io::kRigidTransformTolerance;
using cannula::io::parseTaskFile;
using cannula::io::rigidTransformDeviation;
using json = nlohmann::json;

/// A 4x4 base pose as JSON rows (numbers written with round-trip precision).
json poseJson(const Eigen::Matrix3d& r, const Eigen::Vector3d& t) {
  json rows = json::array();
  for (int i = 0; i < 3; ++i) rows.push_back({r(i, 0), r(i, 1), r(i, 2), t[i]});
  rows.push_back({0.0, 0.0, 0.0, 1.0});
  return rows;
}

json task(const std::string& id, const Eigen::Matrix3d& r, const Eigen::Vector3d& t,
          const Eigen::Vector3d& target) {
  return {{"id", id},
          {"base_pose", poseJson(r, t)},
          {"target", {target.x(), target.y(), target.z()}},
          {"difficulty_level_mm", 30.0}};  // an extra key, ignored
}

/// A rotation far from the axes.
Eigen::Matrix3d someRotation() {
  return Eigen::AngleAxisd(0.7, Eigen::Vector3d(1.0, -2.0, 0.5).normalized()).toRotationMatrix();
}

/// M = R (I + S) with S = diag(s, 0, 0): M^T M - I = diag(2 s + s^2, 0, 0), so M's deviation
/// from orthonormal is 2 s + s^2; its nearest rotation (the polar factor) is R itself, since
/// I + S is symmetric positive definite.
Eigen::Matrix3d stretched(const Eigen::Matrix3d& r, double s) {
  return r * Eigen::Vector3d(1.0 + s, 1.0, 1.0).asDiagonal();
}

std::string taskFileText(const json& tasks, const std::string& units = "") {
  json doc = {{"tasks", tasks}};
  if (!units.empty()) doc["units"] = units;
  return doc.dump();
}

TEST(TaskFile, RotationJustInsideTheToleranceIsReorthonormalised) {
  const Eigen::Matrix3d r = someRotation();
  const double s = 0.25e-5;  // deviation 2 s + s^2 ~ 0.5e-5
  const Eigen::Matrix3d m = stretched(r, s);
  Eigen::Matrix4d h = Eigen::Matrix4d::Identity();
  h.topLeftCorner<3, 3>() = m;
  const double deviation = rigidTransformDeviation(h);
  ASSERT_GT(deviation, 0.4e-5);
  ASSERT_LT(deviation, kRigidTransformTolerance);

  const auto f = parseTaskFile(taskFileText(json::array({task("a", m, {10, 20, 30}, {1, 2, 3})})),
                               "dir/tasks.json");
  ASSERT_EQ(f.tasks.size(), 1u);
  const Eigen::Matrix3d loaded = f.tasks[0].world_from_base.linear();
  EXPECT_LT((loaded.transpose() * loaded - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(),
            1e-12);
  EXPECT_NEAR(loaded.determinant(), 1.0, 1e-12);
  // The nearest rotation of R (I + S) is R; and it is close to what the file says.
  EXPECT_LT((loaded - r).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((loaded - m).cwiseAbs().maxCoeff(), 2.0 * s);
  // Translation and target: mm (the default unit) to m.
  EXPECT_LT((f.tasks[0].world_from_base.translation() - Eigen::Vector3d(0.01, 0.02, 0.03)).norm(),
            1e-15);
  EXPECT_LT((f.tasks[0].target - Eigen::Vector3d(1e-3, 2e-3, 3e-3)).norm(), 1e-18);
}

TEST(TaskFile, RotationBeyondTheToleranceIsRefusedNamingTheTask) {
  const Eigen::Matrix3d r = someRotation();
  const Eigen::Matrix3d m = stretched(r, 1e-5);  // deviation ~2e-5
  const json tasks =
      json::array({task("good", r, {0, 0, 0}, {0, 0, 1}), task("bad", m, {0, 0, 0}, {0, 0, 1})});
  try {
    parseTaskFile(taskFileText(tasks), "lung.json");
    FAIL() << "a rotation 2e-5 from orthonormal was accepted";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("lung.json"), std::string::npos) << what;
    EXPECT_NE(what.find("tasks[1].base_pose"), std::string::npos) << what;
    EXPECT_NE(what.find("rigid"), std::string::npos) << what;
  }
}

TEST(TaskFile, ReflectionIsRefused) {
  const Eigen::Matrix3d reflection = someRotation() * Eigen::Vector3d(1, 1, -1).asDiagonal();
  try {
    parseTaskFile(taskFileText(json::array({task("mirror", reflection, {0, 0, 0}, {0, 0, 1})})));
    FAIL() << "a reflection was accepted";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("tasks[0].base_pose"), std::string::npos) << what;
    EXPECT_NE(what.find("reflection"), std::string::npos) << what;
  }
}

TEST(TaskFile, MetresAndMillimetresGiveTheSameTask) {
  const Eigen::Matrix3d r = someRotation();
  const Eigen::Vector3d t_mm(12.5, -40.0, 1383.95), target_mm(20.0, -35.5, 1400.25);
  const auto in_mm =
      parseTaskFile(taskFileText(json::array({task("x", r, t_mm, target_mm)}), "mm"));
  const auto in_m =
      parseTaskFile(taskFileText(json::array({task("x", r, t_mm * 1e-3, target_mm * 1e-3)}), "m"));
  const auto by_default = parseTaskFile(taskFileText(json::array({task("x", r, t_mm, target_mm)})));
  for (const auto* f : {&in_mm, &in_m, &by_default}) {
    ASSERT_EQ(f->tasks.size(), 1u);
    EXPECT_LT((f->tasks[0].world_from_base.translation() - t_mm * 1e-3).norm(), 1e-12);
    EXPECT_LT((f->tasks[0].target - target_mm * 1e-3).norm(), 1e-12);
    EXPECT_LT((f->tasks[0].world_from_base.linear() - r).cwiseAbs().maxCoeff(), 1e-12);
  }
  EXPECT_THROW(parseTaskFile(taskFileText(json::array({task("x", r, t_mm, target_mm)}), "cm")),
               Error);
}

TEST(TaskFile, DuplicateIdsAreRefused) {
  const Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  const json tasks =
      json::array({task("same", r, {0, 0, 0}, {0, 0, 1}), task("other", r, {0, 0, 0}, {0, 0, 2}),
                   task("same", r, {0, 0, 0}, {0, 0, 3})});
  try {
    parseTaskFile(taskFileText(tasks));
    FAIL() << "a duplicate id was accepted";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("tasks[2].id"), std::string::npos) << what;
    EXPECT_NE(what.find("same"), std::string::npos) << what;
  }
}

// A repeated key was kept last-wins: "units": "mm", "units": "m" read every length in metres.
TEST(TaskFile, RepeatedKeysAreRefusedNamingWhere) {
  const Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  const std::string tasks =
      json::array({task("a", r, {0, 0, 0}, {0, 0, 1}), task("b", r, {0, 0, 0}, {0, 0, 2})}).dump();
  const auto refusal = [](const std::string& text) -> std::string {
    try {
      parseTaskFile(text, "t.json");
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_EQ(refusal(R"({"units": "mm", "units": "m", "tasks": )" + tasks + "}"),
            "t.json: the document: the key 'units' appears twice in one object");
  std::string twice = tasks;
  twice.replace(twice.find("\"id\":\"b\""), 8, "\"id\":\"b\",\"id\":\"c\"");
  EXPECT_EQ(refusal(R"({"tasks": )" + twice + "}"),
            "t.json: tasks[1]: the key 'id' appears twice in one object");
  // The same key in different objects is no repetition.
  EXPECT_EQ(refusal(R"({"units": "mm", "tasks": )" + tasks + "}"), "");
}

TEST(TaskFile, MissingOrMalformedFieldsAreRefusedNamingThem) {
  const json good = task("a", Eigen::Matrix3d::Identity(), {0, 0, 0}, {0, 0, 1});
  const auto refusedWith = [](const std::string& text, const std::string& expected) {
    try {
      parseTaskFile(text, "t.json");
      ADD_FAILURE() << "accepted: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos)
          << e.what() << " (expected " << expected << ")";
    }
  };
  refusedWith("{\"tasks\": [", "not valid JSON: parse error at line 1");
  try {
    parseTaskFile("", "t.json");
    ADD_FAILURE() << "accepted an empty file";
  } catch (const Error& e) {  // the parser's reason, without its library's tag
    EXPECT_EQ(std::string(e.what()).find("[json.exception"), std::string::npos) << e.what();
  }
  refusedWith("[]", "t.json");
  refusedWith("{}", "tasks");
  refusedWith(json({{"tasks", json::array()}}).dump(), "tasks");
  for (const char* key : {"id", "base_pose", "target"}) {
    json t = good;
    t["id"] = "b";
    t.erase(key);
    refusedWith(taskFileText(json::array({good, t})), std::string("tasks[1].") + key);
  }
  {
    json t = good;
    t["id"] = "";
    refusedWith(taskFileText(json::array({t})), "tasks[0].id");
  }
  {
    json t = good;
    t["target"] = {1.0, 2.0};
    refusedWith(taskFileText(json::array({t})), "tasks[0].target");
  }
  {
    json t = good;
    t["base_pose"][3] = {0.0, 0.0, 0.5, 1.0};  // not a homogeneous last row
    refusedWith(taskFileText(json::array({t})), "tasks[0].base_pose");
  }
  {
    json t = good;
    t["base_pose"][1][2] = "0";
    refusedWith(taskFileText(json::array({t})), "tasks[0].base_pose[1][2]");
  }
}

TEST(TaskFile, MeshIsResolvedAgainstTheFilesFolder) {
  const json tasks = json::array({task("a", Eigen::Matrix3d::Identity(), {0, 0, 0}, {0, 0, 1})});
  json doc = {{"tasks", tasks}, {"mesh", "airway.stl"}};
  EXPECT_EQ(parseTaskFile(doc.dump(), "/data/lung/tasks.json").mesh, "/data/lung/airway.stl");
  doc["mesh"] = "../meshes/airway.stl";
  EXPECT_EQ(parseTaskFile(doc.dump(), "data/lung/tasks.json").mesh, "data/meshes/airway.stl");
  doc["mesh"] = "/abs/airway.stl";
  EXPECT_EQ(parseTaskFile(doc.dump(), "data/lung/tasks.json").mesh, "/abs/airway.stl");
  doc.erase("mesh");
  EXPECT_EQ(parseTaskFile(doc.dump(), "data/lung/tasks.json").mesh, "");
  doc["mesh"] = 3;
  EXPECT_THROW(parseTaskFile(doc.dump()), Error);
}

TEST(TaskFile, TheShippedSyntheticTasksLoad) {
  const std::string dir = std::string(CANNULA_SOURCE_DIR) + "/environments/airways";
  const auto f = cannula::io::loadTaskFile(dir + "/bronchial_tree_tasks.json");
  ASSERT_FALSE(f.tasks.empty());
  EXPECT_TRUE(std::filesystem::equivalent(f.mesh, dir + "/bronchial_tree.stl")) << f.mesh;
  for (const auto& t : f.tasks) {
    EXPECT_FALSE(t.id.empty());
    const Eigen::Matrix3d r = t.world_from_base.linear();
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
    // Base and target lie in the tree (metres: the tree is about 0.2 m tall).
    EXPECT_LT(t.world_from_base.translation().norm(), 0.5) << t.id;
    EXPECT_LT((t.target - t.world_from_base.translation()).norm(), 0.1) << t.id;
  }
  EXPECT_THROW(cannula::io::loadTaskFile(dir + "/no_such_tasks.json"), Error);
}

}  // namespace
