# A project that uses an installed dtx the way a library user would:
#   cmake -S tests/consumer -B <dir> -DCMAKE_PREFIX_PATH=<dtx prefix> && cmake --build <dir>
# Built and run by the ctest "install: find_package(dtx) consumer" (run.cmake).
cmake_minimum_required(VERSION 3.23)
project(dtx_consumer LANGUAGES CXX)

find_package(dtx 0.1 REQUIRED)

add_executable(dtx_consumer main.cpp)
target_link_libraries(dtx_consumer PRIVATE dtx::dtx)
