# libFuzzer targets (clang only: -DCMAKE_CXX_COMPILER=clang++ -DSOILBOX_BUILD_FUZZERS=ON), one per
# input surface. Each takes the bytes of one input file and must end in a result or an
# InputError, never a crash, a hang, a sanitizer report or another exception. Seeds: corpus/<name>/.
# tools/run-fuzz runs each for a while; docs/reliability.md says how.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SOILBOX_BUILD_FUZZERS needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++")
endif()
foreach(name IN ITEMS fuzz_scene fuzz_replay fuzz_heightmap fuzz_regress)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE soilbox_core soilbox_flags)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endforeach()
