# Benchmarks: built by default, never part of the test run (see scripts/bench.sh).
find_package(benchmark CONFIG REQUIRED)
set(VOXNORM_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Shared test data folder")

add_executable(normals_bench normals_bench.cpp)
target_link_libraries(normals_bench PRIVATE voxnorm voxnorm_flags benchmark::benchmark)
target_compile_definitions(normals_bench PRIVATE VOXNORM_SHARED_DATA_DEFAULT="${VOXNORM_SHARED_DATA_DIR}")

add_executable(bench_table bench_table.cpp)
target_link_libraries(bench_table PRIVATE voxnorm voxnorm_flags)
target_compile_definitions(bench_table PRIVATE VOXNORM_SHARED_DATA_DEFAULT="${VOXNORM_SHARED_DATA_DIR}")

# Against the peers, side by side: only when Open3D and CGAL are installed (libopen3d-dev,
# libcgal-dev); build with `cmake --build build --target peers_bench`.
find_package(Open3D QUIET)
find_package(CGAL QUIET)
if(Open3D_FOUND AND CGAL_FOUND)
  add_executable(peers_bench peers_bench.cpp)
  target_link_libraries(peers_bench PRIVATE voxnorm Open3D::Open3D CGAL::CGAL)
  # With TBB (libtbb-dev) CGAL's estimators run on all cores (CGAL::Parallel_tag).
  find_package(TBB QUIET)
  include(CGAL_TBB_support OPTIONAL)
  if(TARGET CGAL::TBB_support)
    target_link_libraries(peers_bench PRIVATE CGAL::TBB_support)
  endif()
  set_target_properties(peers_bench PROPERTIES EXCLUDE_FROM_ALL ON)
  message(STATUS "peers_bench: Open3D ${Open3D_VERSION} and CGAL ${CGAL_VERSION} found")
else()
  message(STATUS "peers_bench: not built (install libopen3d-dev and libcgal-dev)")
endif()
