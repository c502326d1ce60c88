# soilbox_core (scene loading, replay, the fixed-step loop, renderer, outputs, regression runner)
# and the soilbox command line.
file(GLOB_RECURSE CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM CORE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
add_library(soilbox_core STATIC ${CORE_SOURCES})
target_include_directories(soilbox_core PUBLIC ${PROJECT_SOURCE_DIR} PRIVATE /usr/include/stb)
target_compile_definitions(soilbox_core PRIVATE SOILBOX_VERSION="${PROJECT_VERSION}")
target_link_libraries(soilbox_core
  PUBLIC vehicle soil
  PRIVATE soilbox_flags PkgConfig::OSMESA tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json
          Threads::Threads)

add_executable(soilbox main.cpp)
target_link_libraries(soilbox PRIVATE soilbox_core CLI11::CLI11 nlohmann_json::nlohmann_json soilbox_flags)
