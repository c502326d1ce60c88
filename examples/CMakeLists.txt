# A program built against an installed Soilbox:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=/where/it/is/installed
#   cmake --build build-examples && build-examples/drive
cmake_minimum_required(VERSION 3.20)
project(soilbox_examples LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Soilbox 0.1 REQUIRED)
add_executable(drive drive.cpp)
target_link_libraries(drive PRIVATE Soilbox::soilbox)
