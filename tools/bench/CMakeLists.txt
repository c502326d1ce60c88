# Google Benchmark programs (not tests: results go to docs/benchmarks.md).
find_package(benchmark REQUIRED)
file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE soilbox_core benchmark::benchmark soilbox_flags)
endforeach()

# The long DEM stability matrix (a table, not a benchmark; see tools/dem-stability/).
add_executable(dem-stability ${PROJECT_SOURCE_DIR}/tools/dem-stability/main.cpp)
target_link_libraries(dem-stability PRIVATE soil soilbox_flags)

# The DEM's solvers side by side on the pile and the column (docs/dem.md, "Solvers compared").
add_executable(dem-solvers ${PROJECT_SOURCE_DIR}/tools/dem-solvers/main.cpp)
target_link_libraries(dem-solvers PRIVATE soil soilbox_flags)

# The DEM step's cost for same-run comparisons of two builds (docs/benchmarks.md, "DEM hot loop").
add_executable(dem-hotloop ${PROJECT_SOURCE_DIR}/tools/dem-hotloop/main.cpp)
target_link_libraries(dem-hotloop PRIVATE soil soilbox_flags)

# Per-step cost and memory of scenes run side by side (tools/bench-site, tools/scaling).
add_executable(scaling-probe ${PROJECT_SOURCE_DIR}/tools/scaling-probe/main.cpp)
target_link_libraries(scaling-probe PRIVATE soilbox_core soilbox_flags)

# Drawbar pull against slip of the default track, the soil model beside Wong (docs/drawbar.csv).
add_executable(drawbar ${PROJECT_SOURCE_DIR}/tools/drawbar/main.cpp)
target_link_libraries(drawbar PRIVATE soil soilbox_flags)
