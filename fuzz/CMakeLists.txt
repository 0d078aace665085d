# libFuzzer harnesses (clang only): cmake -DDTX_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++ ...
# See docs/reliability.md for how to run them.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "DTX_FUZZ needs clang (-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++)")
endif()
file(GLOB _fuzzers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(f ${_fuzzers})
  get_filename_component(name ${f} NAME_WE)
  add_executable(${name} ${f})
  if(name STREQUAL "fuzz_fbx")  # the FBX record tree only: the read stage is enough
    target_link_libraries(${name} PRIVATE dtx::read)
  else()
    target_link_libraries(${name} PRIVATE dtx nlohmann_json::nlohmann_json)
  endif()
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endforeach()
