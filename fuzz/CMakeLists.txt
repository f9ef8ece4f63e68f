# libFuzzer targets (CANNULA_BUILD_FUZZERS=ON, clang): one per parser of outside input, and one
# over the command line. The whole build is instrumented (top-level CMakeLists.txt); these link
# libFuzzer's main.
# scripts/run-fuzz.sh builds them, runs each for a bounded time on its seed corpus
# (fuzz/corpus/<target>/) and reports findings.

function(cannula_fuzzer name)
  add_executable(${name} ${name}.cpp ${ARGN})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(${name} PRIVATE CANNULA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endfunction()

cannula_fuzzer(fuzz_robot_file)
target_link_libraries(fuzz_robot_file PRIVATE cannula_io cannula_kinematics)

cannula_fuzzer(fuzz_scene)
target_link_libraries(fuzz_scene PRIVATE cannula_environment cannula_kinematics)

cannula_fuzzer(fuzz_mesh)
target_link_libraries(fuzz_mesh PRIVATE cannula_environment)

cannula_fuzzer(fuzz_trajectory)
target_link_libraries(fuzz_trajectory PRIVATE cannula_planning)

# The calibration measurement files (cannula/calibration/measurement_files.hpp).
cannula_fuzzer(fuzz_calibration_csv)
target_link_libraries(fuzz_calibration_csv PRIVATE cannula_calibration cannula_io
  cannula_kinematics)

# The command line's numeric and list options, through the tool's own code (src/cli/run.hpp).
cannula_fuzzer(fuzz_cli)
target_link_libraries(fuzz_cli PRIVATE cannula_cli)
target_include_directories(fuzz_cli PRIVATE ${PROJECT_SOURCE_DIR}/src/cli)

add_custom_target(fuzzers DEPENDS fuzz_robot_file fuzz_scene fuzz_mesh fuzz_trajectory
  fuzz_calibration_csv fuzz_cli)
