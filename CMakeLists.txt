cmake_minimum_required(VERSION 3.20)
project(dtx VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

option(DTX_BUILD_TESTS "Build the Catch2 test suite" ON)
option(DTX_BUILD_BENCH "Build the benchmark programs" ON)
option(DTX_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(DTX_FUZZ "Build libFuzzer harnesses (clang only)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

if(DTX_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(DTX_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Dependencies: Debian 12 packages only.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(draco REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CHOLMOD REQUIRED)      # cmake/FindCHOLMOD.cmake (SuiteSparse 5 ships no config)
find_package(PNG REQUIRED)
find_package(Threads REQUIRED)
find_path(TINYGLTF_INCLUDE_DIR tiny_gltf.h REQUIRED)
find_path(NANOFLANN_INCLUDE_DIR nanoflann.hpp REQUIRED)
find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)
find_library(XXHASH_LIBRARY xxhash REQUIRED)

set(DTX_WARNINGS -Wall -Wextra -Wno-unused-parameter)

# One static library per pipeline stage; each globs its own folder so stages
# can grow independently. Data flows one way: core <- read <- prepare <-
# sample <- correspond <- transfer <- write; the CLI assembles them.
function(dtx_stage name)
  cmake_parse_arguments(S "" "" "DEPS" ${ARGN})
  file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${name}/*.cpp)
  if(NOT _src)  # a stage not written yet: header-only placeholder target
    add_library(dtx_${name} INTERFACE)
    target_include_directories(dtx_${name} INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_link_libraries(dtx_${name} INTERFACE Eigen3::Eigen ${S_DEPS})
    return()
  endif()
  add_library(dtx_${name} STATIC ${_src})
  target_include_directories(dtx_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                         PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_options(dtx_${name} PRIVATE ${DTX_WARNINGS})
  target_link_libraries(dtx_${name} PUBLIC Eigen3::Eigen ${S_DEPS})
endfunction()

dtx_stage(core)
function(dtx_private name)
  get_target_property(_type dtx_${name} TYPE)
  if(NOT _type STREQUAL "INTERFACE_LIBRARY")
    cmake_parse_arguments(P "" "" "INCLUDES;LIBS;DEFS" ${ARGN})
    target_include_directories(dtx_${name} PRIVATE ${P_INCLUDES})
    target_link_libraries(dtx_${name} PRIVATE ${P_LIBS})
    target_compile_definitions(dtx_${name} PRIVATE ${P_DEFS})
  endif()
endfunction()

target_include_directories(dtx_core PRIVATE ${XXHASH_INCLUDE_DIR})
target_link_libraries(dtx_core PRIVATE ${XXHASH_LIBRARY} nlohmann_json::nlohmann_json)
target_compile_definitions(dtx_core PRIVATE DTX_VERSION_STRING="${PROJECT_VERSION}")

# src/gltf: tinygltf (the one TINYGLTF_IMPLEMENTATION) and GltfDocument, an
# internal library that read and write both link privately.
dtx_stage(gltf DEPS dtx_core)
target_include_directories(dtx_gltf INTERFACE ${TINYGLTF_INCLUDE_DIR})
dtx_private(gltf INCLUDES ${TINYGLTF_INCLUDE_DIR})

dtx_stage(read DEPS dtx_core)
dtx_private(read LIBS dtx_gltf draco::draco OpenMeshCore nlohmann_json::nlohmann_json)

dtx_stage(prepare DEPS dtx_core)
dtx_stage(sample DEPS dtx_read)
dtx_stage(correspond DEPS dtx_prepare CHOLMOD::CHOLMOD Threads::Threads)
dtx_stage(transfer DEPS dtx_correspond dtx_prepare CHOLMOD::CHOLMOD Threads::Threads)
dtx_private(correspond INCLUDES ${NANOFLANN_INCLUDE_DIR} LIBS nlohmann_json::nlohmann_json)
dtx_stage(write DEPS dtx_sample)
dtx_private(write LIBS dtx_gltf nlohmann_json::nlohmann_json)
dtx_stage(preview DEPS dtx_read dtx_sample)
dtx_private(preview LIBS PNG::PNG)
dtx_stage(batch DEPS dtx_read dtx_prepare dtx_sample dtx_correspond dtx_transfer dtx_write)
dtx_private(batch LIBS nlohmann_json::nlohmann_json)

add_library(dtx INTERFACE)
target_link_libraries(dtx INTERFACE dtx_batch dtx_preview dtx_write dtx_correspond dtx_transfer
                                    dtx_sample dtx_prepare dtx_read dtx_gltf dtx_core)

file(GLOB DTX_CLI_SOURCES CONFIGURE_DEPENDS src/cli/*.cpp)
add_executable(dtx_cli ${DTX_CLI_SOURCES})
set_target_properties(dtx_cli PROPERTIES OUTPUT_NAME dtx)
target_include_directories(dtx_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(dtx_cli PRIVATE ${DTX_WARNINGS})
target_link_libraries(dtx_cli PRIVATE dtx CLI11::CLI11 nlohmann_json::nlohmann_json)

if(DTX_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(DTX_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(DTX_FUZZ)
  add_subdirectory(fuzz)
endif()
