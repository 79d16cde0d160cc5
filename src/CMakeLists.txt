add_library(voxnorm STATIC
  formats/vxl.cpp
  formats/hva.cpp
  formats/byte_reader.hpp
  formats/model.cpp
  io/files.cpp
  io/model_file.cpp
  palette/normal_table.cpp
  shapes/shapes.cpp
  surface/surface.cpp
  normals/estimate.cpp
  normals/tangent.cpp
)
add_library(voxnorm::voxnorm ALIAS voxnorm)
target_include_directories(voxnorm PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(voxnorm PUBLIC cxx_std_20)
target_link_libraries(voxnorm PUBLIC Threads::Threads PRIVATE $<BUILD_INTERFACE:voxnorm_flags>)
set_target_properties(voxnorm PROPERTIES POSITION_INDEPENDENT_CODE ON)
