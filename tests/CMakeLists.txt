find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

# Real models and tables live beside the repository in ../shared/data; tests that need them skip
# (reported as skipped by ctest) when it is absent. VOXNORM_SHARED_DATA overrides the location.
set(VOXNORM_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Shared test data folder")

function(voxnorm_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE voxnorm voxnorm_flags GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    VOXNORM_SHARED_DATA_DEFAULT="${VOXNORM_SHARED_DATA_DIR}"
    VOXNORM_CLI_PATH="$<TARGET_FILE:voxnorm_cli>"
    VOXNORM_EXAMPLE_PATH="$<TARGET_FILE:voxnorm_example>")
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                       PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endfunction()

voxnorm_test(formats_test formats_test.cpp)
voxnorm_test(bad_input_test bad_input_test.cpp)
voxnorm_test(corpus_test corpus_test.cpp)
voxnorm_test(normal_table_test normal_table_test.cpp)
voxnorm_test(files_test files_test.cpp)
voxnorm_test(surface_test surface_test.cpp)
voxnorm_test(tangent_test tangent_test.cpp)
voxnorm_test(estimators_test estimators_test.cpp)
voxnorm_test(summation_test summation_test.cpp)
voxnorm_test(smoothing_test smoothing_test.cpp)
voxnorm_test(eigenvector_test eigenvector_test.cpp)
voxnorm_test(parallel_test parallel_test.cpp)
voxnorm_test(memory_test memory_test.cpp)
target_include_directories(tangent_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
if(VOXNORM_HAVE_FFTW)
  target_compile_definitions(tangent_test PRIVATE VOXNORM_HAVE_FFTW=1)  # tests FieldCorrelator too
endif()
target_include_directories(normal_table_test PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_BINARY_DIR}/src/generated)
add_dependencies(normal_table_test voxnorm)
target_include_directories(summation_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_include_directories(smoothing_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_include_directories(eigenvector_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_include_directories(parallel_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_include_directories(memory_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
voxnorm_test(cli_test cli_test.cpp)
voxnorm_test(normals_cli_test normals_cli_test.cpp)
voxnorm_test(eval_cli_test eval_cli_test.cpp)
find_package(nlohmann_json CONFIG REQUIRED)
foreach(t cli_test normals_cli_test eval_cli_test)
  add_dependencies(${t} voxnorm_cli voxnorm_example)
  target_link_libraries(${t} PRIVATE nlohmann_json::nlohmann_json)
endforeach()
voxnorm_test(render_test render_test.cpp)
add_dependencies(render_test voxnorm_cli)

# find_package(voxnorm) from an installed tree (skipped under sanitizers: the consumer would need
# the same runtime flags).
if(NOT VOXNORM_SANITIZE)
  add_test(NAME Package.FindPackageAfterInstall
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
endif()
voxnorm_test(process_heap_test process_heap_test.cpp ${PROJECT_SOURCE_DIR}/apps/voxnorm/process_heap.cpp)
target_include_directories(process_heap_test PRIVATE ${PROJECT_SOURCE_DIR}/apps/voxnorm)
