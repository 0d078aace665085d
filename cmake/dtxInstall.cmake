# Install rules: the static stage libraries, dtx::dtx, the public headers, the
# dtx tool, and a package config for find_package(dtx). Components:
# dtx_Development (libraries, headers, CMake files) and dtx_Runtime (the tool),
# so `cmake --install build --component dtx_Development` needs no CLI build.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(DTX_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/dtx CACHE STRING
    "Where dtxConfig.cmake is installed, relative to the prefix")

install(TARGETS dtx ${DTX_STAGE_TARGETS} EXPORT dtxTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dtx_Development
        FILE_SET HEADERS DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dtx_Development)
if(DTX_BUILD_CLI)
  install(TARGETS dtx_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT dtx_Runtime)
endif()
install(EXPORT dtxTargets NAMESPACE dtx:: DESTINATION ${DTX_INSTALL_CMAKEDIR} COMPONENT dtx_Development)

configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/dtxConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/dtxConfig.cmake
                              INSTALL_DESTINATION ${DTX_INSTALL_CMAKEDIR})
# 0.x: a minor version may change the API.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/dtxConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/dtxConfig.cmake ${PROJECT_BINARY_DIR}/dtxConfigVersion.cmake
              ${CMAKE_CURRENT_LIST_DIR}/FindCHOLMOD.cmake ${CMAKE_CURRENT_LIST_DIR}/Findxxhash.cmake
              ${CMAKE_CURRENT_LIST_DIR}/Findhttplib.cmake
        DESTINATION ${DTX_INSTALL_CMAKEDIR} COMPONENT dtx_Development)
