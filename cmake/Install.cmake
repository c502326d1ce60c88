# Install rules: the three libraries, the public headers (the fronts soil/SoilWorld.h,
# vehicle/Dozer.h, src/Soilbox.h and the headers they include), the soilbox program, a CMake
# package (find_package(Soilbox): Soilbox::soil, Soilbox::vehicle, Soilbox::soilbox) and a
# pkg-config file (soilbox.pc). Everything is relative to the prefix, so the tree may move.
include(CMakePackageConfigHelpers)

set(SOILBOX_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/Soilbox)
set(SOILBOX_PKGCONFIG_DIR ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# soilbox_flags carries the sanitizer link flags the static libraries need; exported under the
# package's namespace with them.
install(TARGETS soil vehicle soilbox_core soilbox_flags EXPORT SoilboxTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS soilbox RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The headers under the package's own folder, laid out as in the tree (#include "src/Soilbox.h").
foreach(module soil vehicle)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${module}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/soilbox/${module}
          FILES_MATCHING PATTERN "*.h")
endforeach()
file(GLOB SOILBOX_SRC_HEADERS ${PROJECT_SOURCE_DIR}/src/*.h)
install(FILES ${SOILBOX_SRC_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/soilbox/src)

install(EXPORT SoilboxTargets NAMESPACE Soilbox:: DESTINATION ${SOILBOX_CMAKE_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/SoilboxConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/SoilboxConfig.cmake INSTALL_DESTINATION ${SOILBOX_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/SoilboxConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/SoilboxConfig.cmake ${PROJECT_BINARY_DIR}/SoilboxConfigVersion.cmake
        DESTINATION ${SOILBOX_CMAKE_DIR})

# pkg-config: the prefix is found from the .pc file's own folder (${pcfiledir}).
file(RELATIVE_PATH SOILBOX_PC_TO_PREFIX /prefix/${SOILBOX_PKGCONFIG_DIR} /prefix)
configure_file(${PROJECT_SOURCE_DIR}/cmake/soilbox.pc.in ${PROJECT_BINARY_DIR}/soilbox.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/soilbox.pc DESTINATION ${SOILBOX_PKGCONFIG_DIR})
