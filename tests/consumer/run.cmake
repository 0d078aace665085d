# ctest "install: find_package(dtx) consumer": installs dtx from a build
# folder into a fresh prefix, builds tests/consumer against it with
# find_package(dtx) and runs it on samples/target.gltf and samples/source.gltf.
#   cmake -DDTX_BUILD=<build> -DDTX_SOURCE=<source> -DWORK=<scratch folder> -DVERSION=<x.y.z>
#         [-DCONFIG=<type>] [-DCXX=<compiler>] [-DLAUNCHER=ccache] [-DSANITIZE=ON] -P run.cmake
foreach(v DTX_BUILD DTX_SOURCE WORK VERSION)
  if(NOT ${v})
    message(FATAL_ERROR "run.cmake: -D${v}=... is required")
  endif()
endforeach()

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(out "${out}" PARENT_SCOPE)
endfunction()

file(REMOVE_RECURSE ${WORK})
set(prefix ${WORK}/prefix)

# 1. Install only what a library user needs (no dtx tool build required).
set(config_args)
if(CONFIG)
  set(config_args --config ${CONFIG})
endif()
run("cmake --install" ${CMAKE_COMMAND} --install ${DTX_BUILD} --prefix ${prefix} --component dtx_Development ${config_args})

# The installed headers are the public ones only: include/dtx/*.h, among them
# the umbrella; nothing from src/ and no third-party header.
file(GLOB_RECURSE installed RELATIVE ${prefix}/include ${prefix}/include/*)
file(GLOB public RELATIVE ${DTX_SOURCE}/include ${DTX_SOURCE}/include/dtx/*.h)
list(SORT installed)
list(SORT public)
if(NOT installed STREQUAL public)
  message(FATAL_ERROR "installed headers differ from include/dtx/*.h:\n  installed: ${installed}\n  public:    ${public}")
endif()

# 2. Configure and build the consumer against the prefix alone.
set(consumer_args -DCMAKE_PREFIX_PATH=${prefix} -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF)
if(CONFIG)
  list(APPEND consumer_args -DCMAKE_BUILD_TYPE=${CONFIG})
endif()
if(CXX)
  list(APPEND consumer_args -DCMAKE_CXX_COMPILER=${CXX})
endif()
if(LAUNCHER)
  list(APPEND consumer_args -DCMAKE_CXX_COMPILER_LAUNCHER=${LAUNCHER})
endif()
if(SANITIZE)  # dtx's static libraries were built with the sanitizers
  list(APPEND consumer_args "-DCMAKE_CXX_FLAGS=-fsanitize=address,undefined"
                            "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined")
endif()
run("configuring tests/consumer" ${CMAKE_COMMAND} -S ${DTX_SOURCE}/tests/consumer -B ${WORK}/build ${consumer_args})
file(STRINGS ${WORK}/build/CMakeCache.txt dtx_dir REGEX "^dtx_DIR:")
if(NOT dtx_dir MATCHES "=${prefix}/")
  message(FATAL_ERROR "the consumer found dtx outside the install prefix ${prefix}: ${dtx_dir}")
endif()
run("building tests/consumer" ${CMAKE_COMMAND} --build ${WORK}/build ${config_args})

# 3. Run it on the samples: a closed tube with caps (genus 0) with a UV seam,
#    and the animated source prepared as a retarget source.
set(exe ${WORK}/build/dtx_consumer)
if(NOT EXISTS ${exe} AND CONFIG)
  set(exe ${WORK}/build/${CONFIG}/dtx_consumer)
endif()
run("dtx_consumer" ${exe} ${DTX_SOURCE}/samples/target.gltf ${DTX_SOURCE}/samples/source.gltf wave)
message(STATUS "${out}")
if(NOT out MATCHES "^dtx ([^:]+): [^ ]+: vertices ([0-9]+) welded ([0-9]+) triangles ([0-9]+) edges ([0-9]+) components ([0-9]+) boundary_edges ([0-9]+)")
  message(FATAL_ERROR "unexpected consumer output: ${out}")
endif()
set(version ${CMAKE_MATCH_1})
set(V ${CMAKE_MATCH_2})
set(W ${CMAKE_MATCH_3})
set(F ${CMAKE_MATCH_4})
set(E ${CMAKE_MATCH_5})
set(C ${CMAKE_MATCH_6})
set(B ${CMAKE_MATCH_7})
math(EXPR euler "${W} - ${E} + ${F}")
set(problems)
if(NOT version STREQUAL VERSION)
  list(APPEND problems "library version ${version}, project version ${VERSION}")
endif()
if(NOT W LESS V)
  list(APPEND problems "welding merged nothing (${V} -> ${W} vertices) although the sample has a UV seam")
endif()
if(NOT euler EQUAL 2)
  list(APPEND problems "Euler characteristic V-E+F = ${euler}, not 2 (a closed genus-0 surface)")
endif()
if(NOT B EQUAL 0 OR NOT C EQUAL 1)
  list(APPEND problems "${B} boundary edges and ${C} components, not a single closed surface")
endif()
# The prepared side (dtx/side.h): samples/source.gltf is one skinned tube
# whose clip 'wave' (clip 0, 25 keys) bends it.
if(NOT out MATCHES "\nside [^:]+: animated nodes ([0-9]+) vertices ([0-9]+) welded ([0-9]+) clip ([0-9]+) frames ([0-9]+) moved (yes|no)")
  message(FATAL_ERROR "unexpected consumer output for the prepared side: ${out}")
endif()
if(NOT CMAKE_MATCH_1 EQUAL 1 OR NOT CMAKE_MATCH_4 EQUAL 0 OR NOT CMAKE_MATCH_5 EQUAL 25 OR NOT CMAKE_MATCH_6 STREQUAL "yes"
   OR CMAKE_MATCH_3 GREATER CMAKE_MATCH_2)
  list(APPEND problems "prepared side: ${CMAKE_MATCH_1} animated nodes (1), clip ${CMAKE_MATCH_4} (0), "
                       "${CMAKE_MATCH_5} frames (25), moved ${CMAKE_MATCH_6} (yes), welded ${CMAKE_MATCH_3} <= ${CMAKE_MATCH_2}")
endif()
if(problems)
  message(FATAL_ERROR "consumer figures wrong:\n  ${problems}")
endif()
message(STATUS "consumer OK: ${V} render vertices welded to ${W}, V-E+F = ${euler}")
