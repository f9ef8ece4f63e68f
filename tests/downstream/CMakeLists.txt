# A downstream project that uses an installed cannula through find_package: one program per
# target a user links (each run by check_install.cmake, which passes the installed prefix).
cmake_minimum_required(VERSION 3.16)
project(cannula_downstream LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(cannula 0.1 REQUIRED COMPONENTS kinematics environment planning)
# The shipped scenes and robots, installed with the package (cannula_DATA_DIR).
add_compile_definitions(CANNULA_DATA_DIR="${cannula_DATA_DIR}")
# cannula::kinematics alone (Eigen only).
add_executable(kinematics_arc kinematics_arc.cpp)
target_link_libraries(kinematics_arc PRIVATE cannula::kinematics)
# cannula::environment: a shipped scene loaded and a configuration checked against it.
add_executable(environment_scene environment_scene.cpp)
target_link_libraries(environment_scene PRIVATE cannula::environment)
# cannula::planning (OMPL through the package's config): a short query on the shipped scene.
add_executable(planning_query planning_query.cpp)
target_link_libraries(planning_query PRIVATE cannula::planning)
