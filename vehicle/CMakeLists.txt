# Library vehicle: the Bullet world, the tracked dozer, controls, and the coupling of soil forces
# to Bullet bodies. Depends on Bullet (double precision) and soil.
file(GLOB_RECURSE VEHICLE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vehicle STATIC ${VEHICLE_SOURCES})
target_include_directories(vehicle PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vehicle PUBLIC soil PkgConfig::BULLET PRIVATE soilbox_flags)
