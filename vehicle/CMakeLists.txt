# Library vehicle: the Bullet world, the tracked dozer, controls, and the coupling of soil forces
# to Bullet bodies. Depends on Bullet (double precision) and soil.
file(GLOB_RECURSE VEHICLE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vehicle STATIC ${VEHICLE_SOURCES})
target_include_directories(vehicle PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                          $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/soilbox>)
set_target_properties(vehicle PROPERTIES OUTPUT_NAME soilbox_vehicle POSITION_INDEPENDENT_CODE ON)
target_link_libraries(vehicle PUBLIC soil PkgConfig::BULLET PRIVATE soilbox_flags)
