# The Python module `soilbox` (pybind11), built for SOILBOX_PYTHON (Debian's python3 by default)
# into build/python/; python/tests/ is its pytest suite, run by ctest (python_tests).
set(PYBIND11_FINDPYTHON ON)
set(Python_EXECUTABLE ${SOILBOX_PYTHON})
find_package(pybind11 2.6 CONFIG REQUIRED)
pybind11_add_module(soilbox_python MODULE soilbox_module.cpp)
set_target_properties(soilbox_python PROPERTIES OUTPUT_NAME soilbox LIBRARY_OUTPUT_DIRECTORY
                                                ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(soilbox_python PRIVATE soilbox_core soilbox_flags)
target_compile_definitions(soilbox_python PRIVATE SOILBOX_VERSION="${PROJECT_VERSION}")

if(SOILBOX_BUILD_TESTS)
  add_test(NAME python_tests COMMAND ${SOILBOX_PYTHON} -m pytest -q -p no:cacheprovider
                                     ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_tests PROPERTIES TIMEOUT 600 ENVIRONMENT
    "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};PYTHONDONTWRITEBYTECODE=1;SOILBOX_SOURCE_DIR=${PROJECT_SOURCE_DIR};SOILBOX_BINARY=$<TARGET_FILE:soilbox>")
endif()
