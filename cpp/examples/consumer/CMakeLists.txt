# A downstream project that reuses sphcore's headers through its CMake package.
cmake_minimum_required(VERSION 3.18)
project(sphcore_consumer LANGUAGES CXX)

find_package(sphcore 0.1 CONFIG REQUIRED)

add_executable(consumer main.cpp)
# sphcore::openmp: the headers with OpenMP threads and -fno-math-errno -fno-trapping-math;
# sphcore::sphcore alone gives the same results on one thread.
target_link_libraries(consumer PRIVATE sphcore::openmp)
