# Library soil: height grid and mass ledger, terramechanics, excavation, DEM, settle and merge,
# avalanche. Eigen only: no Bullet, no GL, no file I/O.
file(GLOB_RECURSE SOIL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(soil STATIC ${SOIL_SOURCES})
target_include_directories(soil PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(soil PUBLIC Eigen3::Eigen PRIVATE soilbox_flags)
