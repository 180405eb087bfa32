cmake_minimum_required(VERSION 3.18)
project(reenact LANGUAGES CXX)

# The native module must be built for the Python that Blender runs, not whichever python3 is
# first on PATH. We ask Blender itself; REENACT_BLENDER points at another Blender build.
set(REENACT_BLENDER "blender" CACHE STRING "Blender executable whose Python the module targets")
option(REENACT_BUILD_TESTS "Build the GoogleTest suite" ON)
option(REENACT_BUILD_PYTHON "Build the pybind11 module reenact._native" ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc videoio)
find_package(Threads REQUIRED)

file(GLOB REENACT_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/native/src/*.cpp)
add_library(reenact_core STATIC ${REENACT_CORE_SOURCES})
target_include_directories(reenact_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/native/include)
target_link_libraries(reenact_core PUBLIC Eigen3::Eigen ${OpenCV_LIBS} Threads::Threads)
target_compile_options(reenact_core PRIVATE -Wall -Wextra)

if(REENACT_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  file(GLOB REENACT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/native/tests/*_test.cpp)
  add_executable(reenact_tests ${REENACT_TEST_SOURCES})
  target_link_libraries(reenact_tests PRIVATE reenact_core GTest::gtest GTest::gtest_main)
  # Test names are Suite.case; suites are named by area (jacobian, kinematics, visibility, ...)
  # so `ctest -R jacobian` selects an area.
  gtest_discover_tests(reenact_tests DISCOVERY_TIMEOUT 60)
  # The native layers point one way (the order is in native/tools/check_layers.py); the second
  # test shows the check fails on an upward include.
  find_program(REENACT_PYTHON3 NAMES python3 REQUIRED)
  add_test(NAME layers.no_upward_include COMMAND ${REENACT_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/native/tools/check_layers.py)
  add_test(NAME layers.selftest_catches_upward_include
           COMMAND ${REENACT_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/native/tools/check_layers.py --selftest)
  # visibility tests compare projection with cv::projectPoints (calib3d; tests only).
  find_package(OpenCV REQUIRED COMPONENTS calib3d)
  target_link_libraries(reenact_tests PRIVATE opencv_calib3d)
endif()

if(REENACT_BUILD_PYTHON)
  execute_process(
    COMMAND ${REENACT_BLENDER} -b --factory-startup --python-expr
      "import sys, sysconfig; print('REENACT_PY', '%d.%d.%d' % sys.version_info[:3], sysconfig.get_paths()['include'], sep='|')"
    OUTPUT_VARIABLE _blender_out ERROR_QUIET RESULT_VARIABLE _blender_rc)
  string(REGEX MATCH "REENACT_PY\\|([0-9.]+)\\|([^\n]*)" _m "${_blender_out}")
  if(NOT _m)
    message(FATAL_ERROR "Could not ask '${REENACT_BLENDER}' for its Python (rc=${_blender_rc}). "
                        "Install Blender or pass -DREENACT_BLENDER=/path/to/blender.")
  endif()
  set(REENACT_BLENDER_PYTHON_VERSION ${CMAKE_MATCH_1})
  set(REENACT_BLENDER_PYTHON_INCLUDE ${CMAKE_MATCH_2})
  string(REGEX MATCH "^[0-9]+\\.[0-9]+" _pyver_mm ${REENACT_BLENDER_PYTHON_VERSION})
  message(STATUS "Blender runs Python ${REENACT_BLENDER_PYTHON_VERSION} (headers ${REENACT_BLENDER_PYTHON_INCLUDE})")
  if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python${_pyver_mm})
    set(Python3_EXECUTABLE /usr/bin/python${_pyver_mm})
  endif()
  set(Python3_INCLUDE_DIR ${REENACT_BLENDER_PYTHON_INCLUDE})
  find_package(Python3 ${_pyver_mm} EXACT REQUIRED COMPONENTS Interpreter Development.Module)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 CONFIG REQUIRED)
  file(GLOB REENACT_BIND_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/native/python/*.cpp)
  # NO_EXTRAS: no LTO, which made every link slow for no measurable gain here.
  pybind11_add_module(_native MODULE NO_EXTRAS ${REENACT_BIND_SOURCES})
  set_target_properties(_native PROPERTIES CXX_VISIBILITY_PRESET hidden)
  target_link_libraries(_native PRIVATE reenact_core)
  target_compile_definitions(_native PRIVATE REENACT_PYTHON_VERSION="${_pyver_mm}")
  # The add-on finds the module inside its own package.
  set_target_properties(_native PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/addon/reenact)
endif()

# Model benchmark (`./reenact bench model`): FK + Jacobian + visibility cost.
option(REENACT_BUILD_BENCH "Build the benchmarks in bench/" ON)
if(REENACT_BUILD_BENCH)
  add_executable(bench_model ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_model.cpp)
  target_link_libraries(bench_model PRIVATE reenact_core)
endif()

# libFuzzer targets (native/fuzz/fuzz_*.cpp) for native code fed with untrusted input; clang
# only, never part of the normal build (see native/fuzz/fuzz_body.cpp for the commands).
option(REENACT_BUILD_FUZZ "Build the libFuzzer targets in native/fuzz (needs clang)" OFF)
if(REENACT_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "REENACT_BUILD_FUZZ needs clang: CXX=clang++ cmake ... -DREENACT_BUILD_FUZZ=ON")
  endif()
  # The whole core is instrumented, so ASan/UBSan see what a bad input does inside it.
  target_compile_options(reenact_core PUBLIC -fsanitize=fuzzer-no-link,address,undefined
                         -fno-sanitize-recover=undefined -g)
  target_link_options(reenact_core PUBLIC -fsanitize=address,undefined)
  file(GLOB REENACT_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/native/fuzz/fuzz_*.cpp)
  foreach(src ${REENACT_FUZZ_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE reenact_core)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()
