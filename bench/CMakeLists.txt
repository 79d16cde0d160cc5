# Benchmarks: built by default, never part of the test run (see scripts/bench.sh).
find_package(benchmark CONFIG REQUIRED)
set(VOXNORM_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Shared test data folder")

add_executable(normals_bench normals_bench.cpp)
target_link_libraries(normals_bench PRIVATE voxnorm voxnorm_flags benchmark::benchmark)
target_compile_definitions(normals_bench PRIVATE VOXNORM_SHARED_DATA_DEFAULT="${VOXNORM_SHARED_DATA_DIR}")

add_executable(bench_table bench_table.cpp)
target_link_libraries(bench_table PRIVATE voxnorm voxnorm_flags)
target_compile_definitions(bench_table PRIVATE VOXNORM_SHARED_DATA_DEFAULT="${VOXNORM_SHARED_DATA_DIR}")
