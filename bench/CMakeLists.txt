# Benchmark programs (see README.md). Google Benchmark: Debian's libbenchmark-dev.
find_package(benchmark REQUIRED)

# The programs read environments/robots/*.yaml of this source tree unless given --robots-dir.
function(cannula_bench name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE cannula_io cannula_kinematics ${ARGN})
  target_compile_definitions(${name} PRIVATE CANNULA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endfunction()

cannula_bench(bench_fk benchmark::benchmark)
cannula_bench(work_precision)
cannula_bench(cosserat_bench)
cannula_bench(ik_bench)
cannula_bench(collision_bench cannula_environment)
cannula_bench(plan_bench cannula_planning cannula_environment nlohmann_json::nlohmann_json)
# Writes environments/airways/bronchial_tree_tasks.json (the synthetic planning tasks).
cannula_bench(make_tasks)
