cmake_minimum_required(VERSION 3.23)  # FILE_SET HEADERS; Debian 12 ships 3.25
project(dtx VERSION 0.1.0 LANGUAGES C CXX)

# What only dtx's own build wants, never a project that embeds dtx through
# add_subdirectory or FetchContent (libigl's top-level switch): the default
# build type, ccache, sanitizers, tests, benchmarks and install rules default
# on only when dtx is the top-level project.
option(DTX_BUILD_TESTS "Build the test suite" ${PROJECT_IS_TOP_LEVEL})
option(DTX_BUILD_BENCH "Build the benchmark programs" ${PROJECT_IS_TOP_LEVEL})
option(DTX_BUILD_CLI "Build the dtx command-line tool" ON)
option(DTX_INSTALL "Generate install rules (dtx::dtx for find_package)" ${PROJECT_IS_TOP_LEVEL})
option(DTX_CCACHE "Compile through ccache when it is installed" ${PROJECT_IS_TOP_LEVEL})
option(DTX_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer (top level only)" OFF)
option(DTX_FUZZ "Build libFuzzer harnesses (clang only, top level only)" OFF)

if(PROJECT_IS_TOP_LEVEL)
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
  endif()
  if(DTX_FUZZ)
    add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
    add_link_options(-fsanitize=address,undefined)
  endif()
  if(DTX_SANITIZE)
    add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    add_link_options(-fsanitize=address,undefined)
  endif()
elseif(DTX_SANITIZE OR DTX_FUZZ)
  message(WARNING "dtx: DTX_SANITIZE and DTX_FUZZ apply only when dtx is the top-level project; ignored")
endif()
if(DTX_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(CCACHE_PROGRAM ccache)
  if(CCACHE_PROGRAM)
    set(CMAKE_C_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
    set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
  endif()
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

# Dependencies: Debian 12 packages only. The public headers include only
# Eigen (and the standard library); the rest stays inside src/.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(draco REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CHOLMOD REQUIRED)      # cmake/FindCHOLMOD.cmake (SuiteSparse 5 ships no config)
find_package(xxhash REQUIRED)       # cmake/Findxxhash.cmake (Debian ships only a .pc)
find_package(PNG REQUIRED)
find_package(Threads REQUIRED)
find_package(assimp 5 REQUIRED)       # FBX and COLLADA reader (src/read/assimp_*)
find_package(ZLIB REQUIRED)            # the FBX record tree's compressed arrays (src/read/assimp_fbx_tree.cpp)
find_path(TINYGLTF_INCLUDE_DIR tiny_gltf.h REQUIRED)
find_path(NANOFLANN_INCLUDE_DIR nanoflann.hpp REQUIRED)
find_package(httplib REQUIRED)      # cmake/Findhttplib.cmake: cpp-httplib (libcpp-httplib-dev), the editor's server
if(DTX_BUILD_CLI)
  find_package(CLI11 REQUIRED)
endif()

set(DTX_WARNINGS -Wall -Wextra -Wno-unused-parameter)

# Stage libraries (docs/architecture.md). Each stage is src/<stage>/*.cpp with
# the public headers it owns in include/dtx/ (<stage>.h plus HEADERS). Its
# private include path is its own folder only: a stage sees its own private
# headers and the public headers, never another stage's private ones. DEPS are
# exactly the stages whose public headers it includes (src/<stage>/ and its own
# public headers); tests/check_includes.py (ctest "include rules") compares
# them with the includes. INTERNAL marks an internal library (no public
# headers of its own; stages that list it in DEPS include its folder's
# headers; linked, not installed separately). Header-only LIBS that only src/ uses are wrapped in
# $<BUILD_INTERFACE:...> so that an installed dtx does not need them.
#
# Exceptions to "own folder only", as <stage>:<stage whose src/ folder it may
# include>, each with its reason; the include check allows exactly these and
# fails on one that is no longer used.
# (none: write and read share tinygltf through the internal library src/gltf)
set(DTX_PRIVATE_INCLUDE_EXCEPTIONS)

set_property(GLOBAL PROPERTY DTX_LIBRARIES "")
function(dtx_stage name)
  cmake_parse_arguments(S "INTERNAL" "" "DEPS;HEADERS;LIBS;PRIVATE_LIBS;PRIVATE_INCLUDES;DEFS" ${ARGN})
  file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${name}/*.cpp)
  if(NOT _src)
    message(FATAL_ERROR "dtx_stage(${name}): no sources in src/${name}/")
  endif()
  add_library(dtx_${name} STATIC ${_src})
  add_library(dtx::${name} ALIAS dtx_${name})
  set_target_properties(dtx_${name} PROPERTIES EXPORT_NAME ${name})
  set(_headers)
  foreach(h ${name}.h ${S_HEADERS})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/include/dtx/${h})
      list(APPEND _headers ${CMAKE_CURRENT_SOURCE_DIR}/include/dtx/${h})
    elseif(NOT h STREQUAL "${name}.h")
      message(FATAL_ERROR "dtx_stage(${name}): include/dtx/${h} does not exist")
    endif()
  endforeach()
  if(_headers)
    target_sources(dtx_${name} PUBLIC FILE_SET HEADERS BASE_DIRS ${CMAKE_CURRENT_SOURCE_DIR}/include
                   FILES ${_headers})
  endif()
  set(_internal false)
  if(S_INTERNAL)  # an internal library: its folder is its (build-only) interface
    target_include_directories(dtx_${name} INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src/${name}>)
    set(_internal true)
  endif()
  set(_private_dirs ${CMAKE_CURRENT_SOURCE_DIR}/src/${name})
  foreach(e ${DTX_PRIVATE_INCLUDE_EXCEPTIONS})
    if(e MATCHES "^${name}:(.+)$")
      list(APPEND _private_dirs ${CMAKE_CURRENT_SOURCE_DIR}/src/${CMAKE_MATCH_1})
    endif()
  endforeach()
  target_include_directories(dtx_${name} PRIVATE ${_private_dirs} ${S_PRIVATE_INCLUDES})
  target_compile_options(dtx_${name} PRIVATE ${DTX_WARNINGS})
  target_compile_definitions(dtx_${name} PRIVATE ${S_DEFS})
  list(TRANSFORM S_DEPS PREPEND dtx_ OUTPUT_VARIABLE _deps)
  target_link_libraries(dtx_${name} PUBLIC ${_deps} ${S_LIBS} PRIVATE ${S_PRIVATE_LIBS})
  list(TRANSFORM _headers REPLACE "^.*/include/dtx/" "")
  string(REPLACE ";" "\",\"" _d "${S_DEPS}")
  string(REPLACE ";" "\",\"" _h "${_headers}")
  set_property(GLOBAL APPEND_STRING PROPERTY DTX_LIBRARIES
               ",\n    \"${name}\": {\"folder\": \"src/${name}\", \"deps\": [\"${_d}\"], \"headers\": [\"${_h}\"], \"internal\": ${_internal}}")
endfunction()

set(_json $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
dtx_stage(core HEADERS atomic_file.h correspondence.h diagnostics.h error.h hash.h mesh.h parallel.h path_safety.h scratch_file.h union_find.h version.h
          LIBS Eigen3::Eigen
          PRIVATE_LIBS xxhash::xxhash ${_json} DEFS DTX_VERSION_STRING="${PROJECT_VERSION}")
target_compile_features(dtx_core PUBLIC cxx_std_20)
# src/gltf: tinygltf (the one TINYGLTF_IMPLEMENTATION) and GltfDocument, an internal
# library that read and write both use (neither includes the other's private headers).
dtx_stage(gltf INTERNAL PRIVATE_INCLUDES ${TINYGLTF_INCLUDE_DIR})
target_include_directories(dtx_gltf INTERFACE $<BUILD_INTERFACE:${TINYGLTF_INCLUDE_DIR}>)
# src/json: JSON parsing that refuses duplicate keys, for every JSON input (internal).
dtx_stage(json INTERNAL DEPS core PRIVATE_LIBS ${_json})
dtx_stage(read HEADERS asset.h DEPS gltf json core
          PRIVATE_INCLUDES ${TINYGLTF_INCLUDE_DIR} PRIVATE_LIBS draco::draco OpenMeshCore assimp::assimp ZLIB::ZLIB ${_json})
dtx_stage(prepare DEPS core)
dtx_stage(sample DEPS read core)
dtx_stage(correspond HEADERS correspondence_cache.h markers.h DEPS prepare json core
          LIBS CHOLMOD::CHOLMOD Threads::Threads PRIVATE_INCLUDES ${NANOFLANN_INCLUDE_DIR} PRIVATE_LIBS ${_json})
dtx_stage(transfer DEPS core LIBS CHOLMOD::CHOLMOD Threads::Threads)
dtx_stage(write DEPS gltf read sample core PRIVATE_INCLUDES ${TINYGLTF_INCLUDE_DIR} PRIVATE_LIBS ${_json})
dtx_stage(preview DEPS core PRIVATE_LIBS PNG::PNG)
dtx_stage(batch HEADERS pipeline.h side.h options.h DEPS read prepare sample correspond transfer write preview json core
          PRIVATE_LIBS ${_json})
# src/editor: the browser marker editor of `dtx markers edit`; its page and the
# vendored three.js (src/editor/web) are assembled into the library (.incbin),
# so an installed dtx serves them without the source tree.
set(DTX_EDITOR_WEB_DIR ${CMAKE_CURRENT_SOURCE_DIR}/src/editor/web)
dtx_stage(editor DEPS correspond prepare json core LIBS Threads::Threads
          PRIVATE_LIBS httplib::httplib ${_json} DEFS DTX_EDITOR_WEB_DIR="${DTX_EDITOR_WEB_DIR}")
file(GLOB_RECURSE _editor_web CONFIGURE_DEPENDS ${DTX_EDITOR_WEB_DIR}/*)
add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/editor/editor_web_hash.h
                   COMMAND ${CMAKE_COMMAND} -DOUT=${PROJECT_BINARY_DIR}/editor/editor_web_hash.h "-DFILES=${_editor_web}"
                           -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/editor_web_hash.cmake
                   DEPENDS ${_editor_web} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/editor_web_hash.cmake VERBATIM)
target_sources(dtx_editor PRIVATE ${PROJECT_BINARY_DIR}/editor/editor_web_hash.h)
target_include_directories(dtx_editor PRIVATE ${PROJECT_BINARY_DIR}/editor)
set_source_files_properties(src/editor/editor_assets.cpp PROPERTIES OBJECT_DEPENDS "${_editor_web}")

# dtx::dtx: every stage and the umbrella header dtx/dtx.h.
add_library(dtx INTERFACE)
add_library(dtx::dtx ALIAS dtx)
target_sources(dtx INTERFACE FILE_SET HEADERS BASE_DIRS ${CMAKE_CURRENT_SOURCE_DIR}/include
               FILES ${CMAKE_CURRENT_SOURCE_DIR}/include/dtx/dtx.h)
set(DTX_STAGE_TARGETS dtx_core dtx_gltf dtx_json dtx_read dtx_prepare dtx_sample dtx_correspond dtx_transfer dtx_write
                      dtx_preview dtx_batch dtx_editor)
target_link_libraries(dtx INTERFACE ${DTX_STAGE_TARGETS})

if(DTX_BUILD_CLI)
  # The CLI assembles stages; like a stage it sees only src/cli and include/.
  file(GLOB DTX_CLI_SOURCES CONFIGURE_DEPENDS src/cli/*.cpp)
  add_executable(dtx_cli ${DTX_CLI_SOURCES})
  set_target_properties(dtx_cli PROPERTIES OUTPUT_NAME dtx)
  target_include_directories(dtx_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/cli)
  target_compile_options(dtx_cli PRIVATE ${DTX_WARNINGS})
  set(_cli_deps batch editor correspond prepare sample read core)
  list(TRANSFORM _cli_deps PREPEND dtx_ OUTPUT_VARIABLE _deps)
  target_link_libraries(dtx_cli PRIVATE ${_deps} CLI11::CLI11 nlohmann_json::nlohmann_json)
  string(REPLACE ";" "\",\"" _d "${_cli_deps}")
  set_property(GLOBAL APPEND_STRING PROPERTY DTX_LIBRARIES
               ",\n    \"cli\": {\"folder\": \"src/cli\", \"deps\": [\"${_d}\"], \"headers\": []}")
endif()

# The library graph for the include check: folders, DEPS, owned headers.
get_property(_libs GLOBAL PROPERTY DTX_LIBRARIES)
string(SUBSTRING "${_libs}" 1 -1 _libs)
string(REPLACE ";" "\",\"" _exceptions "${DTX_PRIVATE_INCLUDE_EXCEPTIONS}")
file(CONFIGURE OUTPUT ${PROJECT_BINARY_DIR}/dtx_libraries.json CONTENT
     "{\n  \"exceptions\": [\"${_exceptions}\"],\n  \"libraries\": {${_libs}\n  }\n}\n")

if(DTX_INSTALL)
  include(cmake/dtxInstall.cmake)
endif()

if(DTX_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  add_test(NAME "include rules"
           COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/tests/check_includes.py
                   --source-dir ${PROJECT_SOURCE_DIR} --graph ${PROJECT_BINARY_DIR}/dtx_libraries.json)
  if(DTX_INSTALL)
    add_test(NAME "install: find_package(dtx) consumer"
             COMMAND ${CMAKE_COMMAND} -DDTX_BUILD=${PROJECT_BINARY_DIR} -DDTX_SOURCE=${PROJECT_SOURCE_DIR}
                     -DWORK=${PROJECT_BINARY_DIR}/consumer-test -DCONFIG=$<CONFIG>
                     -DVERSION=${PROJECT_VERSION} -DCXX=${CMAKE_CXX_COMPILER}
                     -DLAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER} -DSANITIZE=${DTX_SANITIZE}
                     -P ${PROJECT_SOURCE_DIR}/tests/consumer/run.cmake)
    set_tests_properties("install: find_package(dtx) consumer" PROPERTIES TIMEOUT 600)
  endif()
endif()
if(DTX_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(DTX_FUZZ AND PROJECT_IS_TOP_LEVEL)
  add_subdirectory(fuzz)
endif()
