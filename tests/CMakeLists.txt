find_package(GTest REQUIRED)
include(GoogleTest)

# One test program per unit; each is registered test by test with ctest.
function(cannula_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    CANNULA_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CANNULA_CLI="$<TARGET_FILE:cannula>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

cannula_test(test_robot_file cannula_io cannula_kinematics)
cannula_test(test_io_tables cannula_io cannula_kinematics)
cannula_test(test_links cannula_io cannula_kinematics)
cannula_test(test_equilibrium cannula_io cannula_kinematics)
cannula_test(test_shape cannula_io cannula_kinematics)
cannula_test(test_stability cannula_io cannula_kinematics)
cannula_test(test_extreme_cases cannula_io cannula_kinematics)
cannula_test(test_jacobian cannula_io cannula_kinematics)
cannula_test(test_kinematics_contracts cannula_kinematics)
cannula_test(test_cosserat cannula_io cannula_kinematics)
# The Cosserat workspace (a detail type of the library) is inspected by some tests.
target_include_directories(test_cosserat PRIVATE ${PROJECT_SOURCE_DIR}/src/kinematics)
cannula_test(test_inverse_kinematics cannula_kinematics)
cannula_test(test_mesh cannula_environment)
cannula_test(test_tube_mesh cannula_environment cannula_io cannula_kinematics)
cannula_test(test_capsules cannula_environment)
cannula_test(test_collision cannula_environment)
cannula_test(test_scene cannula_environment cannula_io)
# octomap: the file-format test writes and reads trees with OctoMap itself.
cannula_test(test_octree cannula_environment octomap)
cannula_test(test_airway_generator cannula_environment)
cannula_test(test_state_space cannula_planning)
cannula_test(test_validity cannula_planning)
cannula_test(test_planner cannula_planning cannula_io)
cannula_test(test_diagnosis cannula_planning)
cannula_test(test_concurrency cannula_planning)
cannula_test(test_trajectory cannula_planning cannula_io nlohmann_json::nlohmann_json)
cannula_test(test_cli_plan cannula_io cannula_kinematics nlohmann_json::nlohmann_json)
add_dependencies(test_cli_plan cannula)
cannula_test(test_calibration cannula_calibration cannula_io)
cannula_test(test_cli_calibrate cannula_io cannula_kinematics nlohmann_json::nlohmann_json)
add_dependencies(test_cli_calibrate cannula)
cannula_test(test_stability_suite cannula_planning cannula_environment cannula_io)
cannula_test(test_cli cannula_io cannula_kinematics nlohmann_json::nlohmann_json)
add_dependencies(test_cli cannula)
cannula_test(test_cli_ik cannula_io cannula_kinematics nlohmann_json::nlohmann_json)
add_dependencies(test_cli_ik cannula)
cannula_test(test_cli_interrupt nlohmann_json::nlohmann_json)
add_dependencies(test_cli_interrupt cannula)
cannula_test(test_task_file cannula_io nlohmann_json::nlohmann_json)
cannula_test(test_task_runner cannula_planning cannula_io)
cannula_test(test_cli_tasks nlohmann_json::nlohmann_json)
add_dependencies(test_cli_tasks cannula)
# OpenSSL: the test decodes the page's base64 arrays with its own call.
cannula_test(test_viewer cannula_planning cannula_environment cannula_io nlohmann_json::nlohmann_json)
cannula_test(test_cli_view cannula_planning cannula_environment cannula_io nlohmann_json::nlohmann_json
  OpenSSL::Crypto)
add_dependencies(test_cli_view cannula)
cannula_test(test_design cannula_design cannula_planning cannula_environment cannula_io)
cannula_test(test_cli_design cannula_design cannula_io cannula_kinematics nlohmann_json::nlohmann_json)
add_dependencies(test_cli_design cannula)
# Hostile inputs and fuzzer findings (fuzz/).
cannula_test(test_fuzz_regressions cannula_planning cannula_environment cannula_calibration
  cannula_io cannula_kinematics nlohmann_json::nlohmann_json)

# The installed package works for a downstream CMake project (find_package(cannula)).
add_test(NAME install_and_find_package
  COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DBINARY_DIR=${PROJECT_BINARY_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/downstream_check
    "-DPYTHON=$<$<TARGET_EXISTS:cannula_python>:${Python3_EXECUTABLE}>"
    -DPYTHON_DIR=${CANNULA_PYTHON_INSTALL_DIR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/downstream/check_install.cmake)

# Every C++ snippet of README.md compiles: tests/readme_snippets.py turns each ```cpp block into
# a source file (its header says how); the object library readme_snippets compiles them against
# the library's targets. It is not part of `all`: the test builds it, and fails when a snippet
# does not compile. Editing README.md reruns the extraction (a configure dependency).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
    ${PROJECT_SOURCE_DIR}/README.md ${CMAKE_CURRENT_SOURCE_DIR}/readme_snippets.py)
  execute_process(
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/readme_snippets.py
      ${PROJECT_SOURCE_DIR}/README.md ${CMAKE_CURRENT_BINARY_DIR}/readme_snippets
    OUTPUT_VARIABLE readme_snippet_sources ERROR_VARIABLE readme_snippet_error
    RESULT_VARIABLE readme_snippet_rc)
  if(NOT readme_snippet_rc EQUAL 0)
    message(FATAL_ERROR "tests/readme_snippets.py: ${readme_snippet_error}")
  endif()
  add_library(readme_snippets OBJECT EXCLUDE_FROM_ALL ${readme_snippet_sources})
  target_link_libraries(readme_snippets PRIVATE cannula_planning cannula_calibration cannula_io
    cannula_environment cannula_kinematics)
  # Snippets show results they do not use.
  target_compile_options(readme_snippets PRIVATE -Wno-unused-variable -Wno-unused-but-set-variable)
  add_test(NAME readme_snippets
    COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --target readme_snippets)
else()
  message(STATUS "python3 not found: the test readme_snippets is not defined")
endif()

# `cannula view`'s page in headless Chromium (tests/browser, pytest with python3-selenium and
# chromium-driver). Without them the tests skip and say what to install; ctest then reports
# the test as skipped.
if(Python3_Interpreter_FOUND)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest"
    RESULT_VARIABLE cannula_browser_pytest_rc OUTPUT_QUIET ERROR_QUIET)
  if(cannula_browser_pytest_rc EQUAL 0)
    add_test(NAME viewer_browser_tests
      COMMAND ${Python3_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider
        ${CMAKE_CURRENT_SOURCE_DIR}/browser
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(viewer_browser_tests PROPERTIES
      ENVIRONMENT "CANNULA_CLI=$<TARGET_FILE:cannula>;CANNULA_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
      SKIP_REGULAR_EXPRESSION "the browser tests need"
      TIMEOUT 600)
  endif()
endif()

# The benchmark scripts that make inputs for the measurements (bench/heldout_tasks.py) or run
# the CLI over task files (bench/reach_of_space.sh), on synthetic inputs whose answers follow
# from their geometry (tests/bench, pytest).
if(Python3_Interpreter_FOUND AND cannula_browser_pytest_rc EQUAL 0)
  add_test(NAME bench_script_tests
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/bench
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(bench_script_tests PROPERTIES
    ENVIRONMENT "CANNULA_CLI=$<TARGET_FILE:cannula>")
endif()
