cmake_minimum_required(VERSION 3.20)
project(voxnorm VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(VOXNORM_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VOXNORM_BUILD_BENCH "Build the Google Benchmark targets" ON)
option(VOXNORM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VOXNORM_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(VOXNORM_WERROR "Treat warnings as errors" ON)
# FFTW (GPL-2+) gives the tangent method a summation path whose cost does not grow with the
# radius; without it that method always sums directly.
option(VOXNORM_WITH_FFTW "Use FFTW 3 for the tangent method's whole-grid summation" ON)

include(GNUInstallDirs)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
find_package(Threads REQUIRED)
set(VOXNORM_HAVE_FFTW OFF)
if(VOXNORM_WITH_FFTW)
  find_package(FFTW3)
  if(FFTW3_FOUND)
    set(VOXNORM_HAVE_FFTW ON)
  else()
    message(WARNING "FFTW 3 not found (Debian: libfftw3-dev): building without the tangent method's FFT "
                    "summation (automatic then means direct). -DVOXNORM_WITH_FFTW=OFF silences this.")
  endif()
endif()

# Warnings and sanitizers apply to everything built here, not to consumers of the installed package.
add_library(voxnorm_flags INTERFACE)
target_compile_options(voxnorm_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 reports false -Wrestrict errors inside std::string concatenation (GCC bug 105329).
  target_compile_options(voxnorm_flags INTERFACE -Wno-restrict)
endif()
if(VOXNORM_WERROR)
  target_compile_options(voxnorm_flags INTERFACE -Werror)
endif()
if(VOXNORM_SANITIZE)
  target_compile_options(voxnorm_flags INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(voxnorm_flags INTERFACE -fsanitize=address,undefined)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC documents -Wmaybe-uninitialized as unreliable under -fsanitize; with ASan it reports
    # false positives inside libstdc++ (<regex>, std::function).
    target_compile_options(voxnorm_flags INTERFACE -Wno-maybe-uninitialized)
  endif()
endif()

add_subdirectory(src)
add_subdirectory(apps/voxnorm)

if(VOXNORM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VOXNORM_BUILD_BENCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
if(VOXNORM_FUZZ)
  add_subdirectory(fuzz)
endif()

# Installed package: find_package(voxnorm) gives voxnorm::voxnorm.
include(CMakePackageConfigHelpers)
install(TARGETS voxnorm EXPORT voxnormTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS voxnorm_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/voxnorm DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT voxnormTargets NAMESPACE voxnorm:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/voxnorm)
configure_package_config_file(cmake/voxnormConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/voxnormConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/voxnorm)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/voxnormConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/voxnormConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/voxnormConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/voxnorm)
if(VOXNORM_HAVE_FFTW)
  install(FILES cmake/FindFFTW3.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/voxnorm)
endif()
