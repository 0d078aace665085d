find_package(Catch2 2 REQUIRED)
include(Catch)

add_library(dtx_test_main OBJECT main.cpp)
target_link_libraries(dtx_test_main PUBLIC Catch2::Catch2)

# The real assets the tests use, carried in tests/data (origin and terms in each folder's README.md).
set(DTX_TEST_COMMON_DEFS
    DTX_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
    DTX_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    DTX_BINARY_DIR="${PROJECT_BINARY_DIR}"
    DTX_EXE="${PROJECT_BINARY_DIR}/dtx")
add_test(NAME "tests: data carried in the repository" COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_data.sh ${PROJECT_SOURCE_DIR})
# Blender's glTF importer replays long-clip outputs (skips, saying so, without Blender).
add_test(NAME "blender: long-clip outputs replay in Blender within the reported error"
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/blender/replay_test.sh ${PROJECT_BINARY_DIR}/dtx ${PROJECT_SOURCE_DIR})
set_tests_properties("blender: long-clip outputs replay in Blender within the reported error"
                     PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)

# One test executable per stage folder: tests/<stage>/*.cpp -> test_<stage>.
foreach(stage core read prepare sample transfer correspond write cli preview batch editor)
  file(GLOB _tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*.cpp)
  if(_tests)
    add_executable(test_${stage} ${_tests} $<TARGET_OBJECTS:dtx_test_main>)
    # A stage's tests link that stage (and what it depends on) plus the reader
    # for real assets (and correspond, with which the transfer tests build
    # correspondences), so a stage still being written elsewhere doesn't block
    # them; the CLI and batch tests link everything.
    if(stage STREQUAL "cli" OR stage STREQUAL "batch")
      target_link_libraries(test_${stage} PRIVATE dtx)
    elseif(stage STREQUAL "core")
      target_link_libraries(test_${stage} PRIVATE dtx_core)
    else()
      target_link_libraries(test_${stage} PRIVATE dtx_${stage} dtx_read dtx_prepare dtx_correspond dtx_core)
    endif()
    if(stage STREQUAL "read")  # FBX ground truth poses its meshes (tests/read/test_fbx_*.cpp)
      target_link_libraries(test_read PRIVATE dtx_sample)
    endif()
    if(stage STREQUAL "editor" OR stage STREQUAL "cli")  # HTTP clients of the marker editor
      target_link_libraries(test_${stage} PRIVATE httplib::httplib)
    endif()
    target_link_libraries(test_${stage} PRIVATE Catch2::Catch2 nlohmann_json::nlohmann_json)
    target_include_directories(test_${stage} PRIVATE ${PROJECT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_definitions(test_${stage} PRIVATE ${DTX_TEST_COMMON_DEFS})
    catch_discover_tests(test_${stage} TEST_PREFIX "${stage}: " WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                         PROPERTIES TIMEOUT 600)
  endif()
endforeach()

# The marker editor in a real browser: Debian's chromium, headless, driven by
# puppeteer-core (tests/js/package.json); the screenshot stays in the build folder.
add_test(NAME "editor: dtx markers edit in headless chromium (puppeteer-core)"
         COMMAND node ${CMAKE_CURRENT_SOURCE_DIR}/js/markers_editor.mjs --dtx $<TARGET_FILE:dtx_cli>
                 --data ${CMAKE_CURRENT_SOURCE_DIR}/data --out ${PROJECT_BINARY_DIR}/tests/artifacts)
set_tests_properties("editor: dtx markers edit in headless chromium (puppeteer-core)" PROPERTIES TIMEOUT 300)
