# One GoogleTest executable per test_*.cpp; tests may include library internals.
find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE soilbox_core GTest::gtest_main soilbox_flags
    nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
  target_include_directories(${name} PRIVATE /usr/include/stb)
  target_compile_definitions(${name} PRIVATE
    SOILBOX_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SOILBOX_BINARY="$<TARGET_FILE:soilbox>")
  add_dependencies(${name} soilbox)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()
