#pragma once
// Scenes for the planning tests, written into a temporary folder.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "cannula/environment/scene.hpp"

namespace cannula::test {

/// A temporary folder per test, removed afterwards; scene() writes a scene file there.
class SceneFolder : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           (std::string("cannula_planning_") + info->test_suite_name() + "_" + info->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  /// A scene (mm) with the given robot of environments/robots, base at the origin along +z,
  /// and the given `environment:` entries (YAML flow sequence items, one per string).
  environment::Scene scene(const std::string& robot,
                           const std::vector<std::string>& environment = {}) {
    const std::filesystem::path path = dir_ / "scene.yaml";
    std::ofstream out(path);
    out << "length_unit: mm\nrobot: " << CANNULA_SOURCE_DIR << "/environments/robots/" << robot
        << ".yaml\nbase_pose: {position: [0, 0, 0], rotation_rpy_deg: [0, 0, 0]}\n";
    if (!environment.empty()) {
      out << "environment:\n";
      for (const std::string& e : environment) out << "  - " << e << '\n';
    }
    out.close();
    return environment::Scene::load(path.string());
  }

  std::filesystem::path dir_;
};

}  // namespace cannula::test
