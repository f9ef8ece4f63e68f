cmake_minimum_required(VERSION 3.16)
project(cannula VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# Shared libraries by default: cannula::io then keeps yaml-cpp private, and a downstream project
# that only uses cannula::kinematics needs Eigen alone.
option(BUILD_SHARED_LIBS "Build shared libraries" ON)

option(CANNULA_BUILD_TESTS "Build the GoogleTest suite" ON)
option(CANNULA_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
# libFuzzer targets (fuzz/, clang only): every target is then instrumented for libFuzzer, ASan
# and UBSan. Off by default; scripts/run-fuzz.sh configures its own build with it.
option(CANNULA_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang)" OFF)
# The Python module (python/): on by default when pybind11 and the Python headers are found.
# A sanitizer build turns it off (an instrumented module does not load into a plain python3).
set(CANNULA_BUILD_PYTHON AUTO CACHE STRING "Build the Python module cannula: ON, OFF or AUTO")

include(GNUInstallDirs)
# Installed libraries find each other beside themselves ($ORIGIN: a library's private
# dependencies on the other cannula libraries resolve without LD_LIBRARY_PATH), the command
# finds them in ../lib.
set(CMAKE_INSTALL_RPATH "$ORIGIN;$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
# SHA-256 of input files (io/file_digest.hpp): libcrypto (libssl-dev).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)

add_compile_options(-Wall -Wextra -Wpedantic)
if(CANNULA_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "CANNULA_BUILD_FUZZERS needs clang (libFuzzer): "
      "configure with -DCMAKE_CXX_COMPILER=clang++ (scripts/run-fuzz.sh does)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all
    -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# --- cannula::kinematics: Eigen only --------------------------------------------------------
add_library(cannula_kinematics
  src/version.cpp
  src/error.cpp
  src/kinematics/robot_model.cpp
  src/kinematics/links.cpp
  src/kinematics/equilibrium.cpp
  src/kinematics/shape.cpp
  src/kinematics/forward_kinematics.cpp
  src/kinematics/cosserat_integrator.cpp
  src/kinematics/cosserat_shooting.cpp
  src/kinematics/cosserat_jacobian.cpp
  src/kinematics/stability.cpp
  src/kinematics/sampling.cpp
  src/kinematics/jacobian.cpp
  src/kinematics/inverse_kinematics.cpp
)
add_library(cannula::kinematics ALIAS cannula_kinematics)
set_target_properties(cannula_kinematics PROPERTIES EXPORT_NAME kinematics OUTPUT_NAME cannula_kinematics)
target_include_directories(cannula_kinematics PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(cannula_kinematics PUBLIC Eigen3::Eigen)
set_source_files_properties(src/version.cpp PROPERTIES
  COMPILE_DEFINITIONS CANNULA_VERSION="${PROJECT_VERSION}")

# --- cannula::io: robot and scene files (yaml-cpp), length units, CSV tables -----------------
add_library(cannula_io
  src/io/yaml_strict.cpp
  src/io/length_unit.cpp
  src/io/robot_file.cpp
  src/io/scene_file.cpp
  src/io/csv.cpp
  src/io/ik_targets.cpp
  src/io/atomic_file.cpp
  src/io/text_file.cpp
  src/io/task_file.cpp
  src/io/design_space_file.cpp
  src/io/file_digest.cpp
)
add_library(cannula::io ALIAS cannula_io)
set_target_properties(cannula_io PROPERTIES EXPORT_NAME io OUTPUT_NAME cannula_io)
target_include_directories(cannula_io PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(cannula_io PUBLIC cannula_kinematics PRIVATE yaml-cpp nlohmann_json::nlohmann_json
  OpenSSL::Crypto)

# --- cannula::environment: meshes (assimp), collision (FCL) ------------------------------------
find_package(fcl REQUIRED)
find_package(assimp REQUIRED)
find_package(octomap REQUIRED)
add_library(cannula_environment
  src/environment/mesh.cpp
  src/environment/primitives.cpp
  src/environment/capsules.cpp
  src/environment/mesh_obstacle.cpp
  src/environment/collision.cpp
  src/environment/collision_mesh_walk.cpp
  src/environment/collision_octree.cpp
  src/environment/scene.cpp
  src/environment/plausibility.cpp
  src/environment/octree.cpp
  src/environment/airway_generator.cpp
  src/environment/tube_mesh.cpp
)
add_library(cannula::environment ALIAS cannula_environment)
set_target_properties(cannula_environment PROPERTIES EXPORT_NAME environment
  OUTPUT_NAME cannula_environment)
target_include_directories(cannula_environment PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# FCL and assimp stay private: no header of theirs is in include/cannula/.
target_link_libraries(cannula_environment PUBLIC cannula_kinematics
  PRIVATE cannula_io fcl assimp::assimp octomap)

# --- cannula::calibration: parameter estimates and the seed's calibrations (Eigen only) --------
add_library(cannula_calibration
  src/calibration/parameters.cpp
  src/calibration/bifurcation_fit.cpp
  src/calibration/shape_fit.cpp
  src/calibration/levenberg_marquardt.cpp
  src/calibration/measurement_files.cpp
)
add_library(cannula::calibration ALIAS cannula_calibration)
set_target_properties(cannula_calibration PROPERTIES EXPORT_NAME calibration
  OUTPUT_NAME cannula_calibration)
target_include_directories(cannula_calibration PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# The measurement files are read with cannula::io's CSV reader (private).
target_link_libraries(cannula_calibration PUBLIC cannula_kinematics PRIVATE cannula_io)

# --- cannula::planning: OMPL -----------------------------------------------------------------
# OMPL 1.5 exports variables, not a target: wrap them. Only OMPL's own include folder is used
# (its OMPL_INCLUDE_DIRS also lists /usr/include, which must not become a -I flag). The paths
# are this machine's, so they are the build tree's only: the installed cannula::ompl gets its
# paths from the OMPL that cannulaConfig.cmake finds where it is used (cmake/cannulaConfig.cmake.in).
find_package(ompl REQUIRED)
add_library(cannula_ompl INTERFACE)
set_target_properties(cannula_ompl PROPERTIES EXPORT_NAME ompl)
target_include_directories(cannula_ompl SYSTEM INTERFACE $<BUILD_INTERFACE:${OMPL_INCLUDE_DIR}>)
foreach(lib IN LISTS OMPL_LIBRARIES)
  target_link_libraries(cannula_ompl INTERFACE $<BUILD_INTERFACE:${lib}>)
endforeach()
# The viewer's page (planning/viewer.hpp): the template is built into the library; three.js is
# read when a page is made, from Debian's libjs-three (or $CANNULA_THREE_JS_DIR), so the build
# does not need it.
set(CANNULA_VIEWER_TEMPLATE ${CMAKE_CURRENT_SOURCE_DIR}/planners/viewer.html)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CANNULA_VIEWER_TEMPLATE})
file(READ ${CANNULA_VIEWER_TEMPLATE} CANNULA_VIEWER_HTML)
set(CANNULA_THREE_JS_DIR "/usr/share/javascript/three" CACHE PATH
  "folder of three.min.js and examples/js/controls/OrbitControls.js (libjs-three)")
configure_file(planners/view_page.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/view_page.cpp @ONLY)
add_library(cannula_planning
  planners/state_space.cpp
  planners/validity.cpp
  planners/ompl_setup.cpp
  planners/planning_context.cpp
  planners/diagnosis.cpp
  planners/planner.cpp
  planners/trajectory_timing.cpp
  planners/trajectory_file.cpp
  planners/trajectory_validation.cpp
  planners/task_runner.cpp
  planners/viewer.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/generated/view_page.cpp
)
add_library(cannula::planning ALIAS cannula_planning)
set_target_properties(cannula_planning PROPERTIES EXPORT_NAME planning OUTPUT_NAME cannula_planning)
target_include_directories(cannula_planning PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# The OMPL pieces' headers (ompl_setup.hpp, ompl_context.hpp, state_space.hpp) include OMPL:
# public.
# libcrypto: the viewer page's base64 (EVP_EncodeBlock).
target_link_libraries(cannula_planning PUBLIC cannula_environment cannula_kinematics cannula_ompl
  PRIVATE cannula_io nlohmann_json::nlohmann_json OpenSSL::Crypto)
target_include_directories(cannula_planning PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/planners)

# --- cannula::design: robots designed for an anatomy (pagmo2, private) -----------------------
find_package(Pagmo REQUIRED)
# The default design space is built into the library (design::defaultDesignSpace()).
set(CANNULA_DEFAULT_SPACE ${CMAKE_CURRENT_SOURCE_DIR}/environments/design/bronchoscope_3tube.yaml)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CANNULA_DEFAULT_SPACE})
file(READ ${CANNULA_DEFAULT_SPACE} CANNULA_DEFAULT_SPACE_TEXT)
configure_file(src/design/default_space.cpp.in
  ${CMAKE_CURRENT_BINARY_DIR}/generated/design_default_space.cpp @ONLY)
add_library(cannula_design
  src/design/design_vector.cpp
  src/design/objective.cpp
  src/design/search.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/generated/design_default_space.cpp
)
add_library(cannula::design ALIAS cannula_design)
set_target_properties(cannula_design PROPERTIES EXPORT_NAME design OUTPUT_NAME cannula_design)
target_include_directories(cannula_design PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# design.hpp includes the planning, environment and io headers: public. No pagmo header is in
# include/cannula/: private.
target_link_libraries(cannula_design PUBLIC cannula_planning cannula_environment cannula_io
  cannula_kinematics PRIVATE Pagmo::pagmo)

# --- the Python module (pybind11) -----------------------------------------------------------
if(CANNULA_BUILD_TESTS)
  enable_testing()  # before python/, which defines the test python_tests
endif()
if(NOT CANNULA_BUILD_PYTHON STREQUAL "OFF" AND NOT CANNULA_BUILD_FUZZERS)
  # Debian's interpreter (the one python3-numpy and python3-pytest are installed for) rather
  # than whichever python3 comes first on PATH.
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module)
  if(Python3_FOUND)
    find_package(pybind11 2.6 CONFIG QUIET)
  endif()
  if(Python3_FOUND AND pybind11_FOUND)
    add_subdirectory(python)
  elseif(CANNULA_BUILD_PYTHON STREQUAL "ON")
    message(FATAL_ERROR "CANNULA_BUILD_PYTHON=ON needs pybind11 (pybind11-dev) and the Python "
      "headers (python3-dev)")
  else()
    message(STATUS "pybind11 or the Python headers not found: the Python module is not built")
  endif()
endif()

# --- the command-line tool ------------------------------------------------------------------
# Everything but main() is a static library: the tool and the command-line fuzz target
# (fuzz/fuzz_cli.cpp) run the same code (src/cli/run.hpp).
add_library(cannula_cli STATIC
  src/cli/run.cpp
  src/cli/commands.cpp
  src/cli/exit_codes.cpp
  src/cli/command_support.cpp
  src/cli/kinematics_commands.cpp
  src/cli/ik_command.cpp
  src/cli/check_command.cpp
  src/cli/plan_commands.cpp
  src/cli/tasks_command.cpp
  src/cli/failure_json.cpp
  src/cli/cli_util.cpp
  src/cli/calibrate_commands.cpp
  src/cli/interrupt.cpp
  src/cli/design_command.cpp
  src/cli/export_command.cpp
  src/cli/view_command.cpp
)
target_link_libraries(cannula_cli PUBLIC cannula_design cannula_calibration cannula_planning
  cannula_environment cannula_io cannula_kinematics nlohmann_json::nlohmann_json CLI11::CLI11)
add_executable(cannula src/cli/main.cpp)
target_link_libraries(cannula PRIVATE cannula_cli)

# --- examples -------------------------------------------------------------------------------
add_executable(example_fk examples/fk.cpp)
target_link_libraries(example_fk PRIVATE cannula_io cannula_kinematics)
add_executable(generate_airways examples/generate_airways.cpp)
target_link_libraries(generate_airways PRIVATE cannula_environment)
add_executable(example_ik_query examples/ik_query.cpp)
target_link_libraries(example_ik_query PRIVATE cannula_io cannula_kinematics)
add_executable(example_plan_airway examples/plan_airway.cpp)
target_link_libraries(example_plan_airway PRIVATE cannula_planning)

# --- install and export ---------------------------------------------------------------------
install(TARGETS cannula_kinematics cannula_io cannula_calibration cannula_environment cannula_ompl
  cannula_planning cannula_design EXPORT cannulaTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS cannula RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/cannula DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY environments/ DESTINATION ${CMAKE_INSTALL_DATADIR}/cannula)
install(EXPORT cannulaTargets NAMESPACE cannula:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cannula)
include(CMakePackageConfigHelpers)
set(CANNULA_DATA_DIR ${CMAKE_INSTALL_DATADIR}/cannula)
configure_package_config_file(cmake/cannulaConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/cannulaConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cannula
  PATH_VARS CANNULA_DATA_DIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/cannulaConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/cannulaConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/cannulaConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cannula)

if(CANNULA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CANNULA_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(CANNULA_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

# The API reference: target `doc` (docs/CMakeLists.txt), defined only when doxygen is found.
add_subdirectory(docs)
