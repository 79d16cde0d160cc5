add_library(voxnorm STATIC
  formats/vxl.cpp
  formats/hva.cpp
  formats/byte_reader.hpp
  formats/model.cpp
  io/files.cpp
  io/model_file.cpp
  common/cpu.cpp
  common/memory.cpp
  palette/normal_table.cpp
  palette/normal_entries.hpp
  palette/cell_index.hpp
  shapes/shapes.cpp
  surface/surface.cpp
  normals/estimate.cpp
  normals/tangent.cpp
  normals/neighbors.cpp
  normals/cubed.cpp
  normals/kernel_sums.cpp
  normals/separable_sums.cpp
  normals/gaussian.cpp
  normals/covariance.cpp
  normals/pca.cpp
  normals/default.cpp
  normals/direct_sums_avx.cpp
  normals/smoothing.cpp
  normals/smoothing_avx.cpp
  normals/plane_refit.cpp
  normals/smoothing_gather.hpp
  evaluation/evaluation.cpp
  evaluation/mesh.cpp
  render/render.cpp
  render/palette.cpp
  render/png.cpp
)
add_library(voxnorm::voxnorm ALIAS voxnorm)
# The normal tables' cube-map cell indices are fixed: generated once at build time
# (palette/cell_index.hpp) instead of in every process.
add_executable(voxnorm_make_cell_index palette/make_cell_index.cpp)
target_include_directories(voxnorm_make_cell_index PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(voxnorm_make_cell_index PRIVATE voxnorm_flags)
set(voxnorm_generated ${CMAKE_CURRENT_BINARY_DIR}/generated)
add_custom_command(
  OUTPUT ${voxnorm_generated}/cell_index_tables.inc
  COMMAND ${CMAKE_COMMAND} -E make_directory ${voxnorm_generated}
  COMMAND voxnorm_make_cell_index ${voxnorm_generated}/cell_index_tables.inc
  DEPENDS voxnorm_make_cell_index
  COMMENT "Generating the normal tables' cell indices")
target_sources(voxnorm PRIVATE ${voxnorm_generated}/cell_index_tables.inc)
# Eigen is header-only and used only inside the library (3x3 eigenvectors).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
target_link_libraries(voxnorm PRIVATE $<BUILD_INTERFACE:Eigen3::Eigen>)
# libpng writes the previews of render/ (a static library: consumers find it again, see
# cmake/voxnormConfig.cmake.in).
find_package(PNG REQUIRED)
target_link_libraries(voxnorm PRIVATE PNG::PNG)
# FFTW: the whole-grid (FFT) summation of `tangent`, `cubed` and `gaussian` (normals/fft_correlation.cpp,
# normals/kernel_sums.cpp).
if(VOXNORM_HAVE_FFTW)
  target_sources(voxnorm PRIVATE normals/fft_correlation.cpp)
  target_link_libraries(voxnorm PRIVATE FFTW3::fftw3)
  target_compile_definitions(voxnorm PRIVATE VOXNORM_HAVE_FFTW=1)
endif()
target_include_directories(voxnorm PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${voxnorm_generated})
target_include_directories(voxnorm PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(voxnorm PUBLIC cxx_std_20)
target_link_libraries(voxnorm PUBLIC Threads::Threads PRIVATE $<BUILD_INTERFACE:voxnorm_flags>)
set_target_properties(voxnorm PROPERTIES POSITION_INDEPENDENT_CODE ON)
