# Library soil: height grid and mass ledger, terramechanics, excavation, DEM, settle and merge,
# avalanche. Eigen only: no Bullet, no GL, no file I/O.
file(GLOB_RECURSE SOIL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(soil STATIC ${SOIL_SOURCES})
target_include_directories(soil PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                       $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/soilbox>)
# Position-independent, so the libraries link into shared objects (the Python module, users' own).
set_target_properties(soil PROPERTIES OUTPUT_NAME soilbox_soil POSITION_INDEPENDENT_CODE ON)
target_link_libraries(soil PUBLIC Eigen3::Eigen PRIVATE soilbox_flags)
