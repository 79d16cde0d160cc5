# A project outside the tree that uses the installed library, as an embedder would.
cmake_minimum_required(VERSION 3.20)
project(voxnorm_consumer CXX)
find_package(voxnorm REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE voxnorm::voxnorm)
