# libFuzzer targets fuzz_vxl, fuzz_hva and fuzz_normals (-DVOXNORM_FUZZ=ON with clang; scripts/fuzz.sh drives them).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "VOXNORM_FUZZ needs clang for libFuzzer: configure with -DCMAKE_CXX_COMPILER=clang++")
endif()

# UBSan findings must stop the run, or libFuzzer would only print them and carry on.
set(voxnorm_fuzz_sanitize address,undefined)
set(voxnorm_fuzz_compile_flags -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)

# The readers live in the library: without coverage instrumentation there the fuzzer would be blind to
# the code it is meant to explore. Everything else linking the library (CLI, example) then needs the
# sanitizer runtimes; libFuzzer itself is linked into the fuzz targets only.
target_compile_options(voxnorm PRIVATE -fsanitize=fuzzer-no-link,${voxnorm_fuzz_sanitize}
                       ${voxnorm_fuzz_compile_flags})
target_link_options(voxnorm INTERFACE $<BUILD_INTERFACE:-fsanitize=${voxnorm_fuzz_sanitize}>)

foreach(format vxl hva normals)
  add_executable(fuzz_${format} fuzz_${format}.cpp)
  target_compile_options(fuzz_${format} PRIVATE -fsanitize=fuzzer,${voxnorm_fuzz_sanitize}
                         ${voxnorm_fuzz_compile_flags})
  target_link_options(fuzz_${format} PRIVATE -fsanitize=fuzzer,${voxnorm_fuzz_sanitize})
  target_link_libraries(fuzz_${format} PRIVATE voxnorm voxnorm_flags)
endforeach()
