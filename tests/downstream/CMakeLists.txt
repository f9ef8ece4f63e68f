# A downstream project that uses an installed cannula through find_package.
cmake_minimum_required(VERSION 3.16)
project(cannula_downstream LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(cannula 0.1 REQUIRED)
add_executable(downstream main.cpp)
target_link_libraries(downstream PRIVATE cannula::kinematics)
