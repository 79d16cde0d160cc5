find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
add_executable(voxnorm_cli
  main.cpp
  cli_common.cpp
  process_heap.cpp
  cmd_info.cpp
  cmd_convert.cpp
  cmd_normals.cpp
  cmd_eval.cpp
  cmd_compare.cpp
  cmd_render.cpp
)
set_target_properties(voxnorm_cli PROPERTIES OUTPUT_NAME voxnorm)
target_link_libraries(voxnorm_cli PRIVATE voxnorm CLI11::CLI11 nlohmann_json::nlohmann_json voxnorm_flags)

add_executable(voxnorm_example ../voxnorm-example/main.cpp)
set_target_properties(voxnorm_example PROPERTIES OUTPUT_NAME voxnorm-example)
target_link_libraries(voxnorm_example PRIVATE voxnorm voxnorm_flags)
