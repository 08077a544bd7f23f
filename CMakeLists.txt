cmake_minimum_required(VERSION 3.18)
project(sasc VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Inside `pip install .` (scikit-build-core sets SKBUILD) build the Python module only; a plain
# `cmake -S . -B build` builds the core, the GoogleTest binary and the benchmark.
if(DEFINED SKBUILD)
  set(_sasc_standalone OFF)
  set(_sasc_python ON)
else()
  set(_sasc_standalone ON)
  set(_sasc_python OFF)
endif()
option(SASC_BUILD_PYTHON "Build the pybind11 module sasc._core" ${_sasc_python})
option(SASC_BUILD_TESTS "Build the GoogleTest suite" ${_sasc_standalone})
option(SASC_BUILD_BENCH "Build the benchmark binary" ${_sasc_standalone})
# AddressSanitizer + UndefinedBehaviorSanitizer on the core and everything linking it (`make sanitize`).
option(SASC_SANITIZE "Build the core and the tests with -fsanitize=address,undefined" OFF)
# A tree that is built from scratch and never rebuilt piece by piece (the sanitizer tree, made anew
# by every CI run) can compile each plant's pieces as one unit instead (CMake's unity build, one
# group per plant): the pieces of one plant share their model's functions and Eigen's kernels for
# its sizes, which one unit instruments and optimises once. Sanitized, the cart-pole's 8 units took
# 56 s one by one and 32 s as one (docs/performance.md). Off elsewhere: an edit to one piece's
# header would recompile the plant's whole unit.
option(SASC_UNITY_INSTANCES "Compile each plant's solver pieces as one unit (default: on with SASC_SANITIZE)" ${SASC_SANITIZE})
# libFuzzer target fuzz/fuzz_config.cpp (`make fuzz`); needs clang.
# With SASC_SANITIZE too (`make sanitize` and `make fuzz` share that tree, build/sanitize), the fuzz
# target links the very core the sanitized tests link: the core is compiled once for both.
option(SASC_FUZZ "Build the libFuzzer target sasc_fuzz_config (clang only)" OFF)

# Link-time optimisation. Off by default: an LTO build of the Python module (GCC 12.2) returned
# RK4 Jacobians off by 1e-3 relative after an unrelated change to sasc.hpp (tests/python/
# test_model.py caught it), while the same sources without LTO, and C++ LTO builds of the same
# code, were right; the cause is not found yet. Since the model, sin_cos and the generator became
# inline in the headers, LTO gains little (bench/README.md: within 10% on every case).
option(SASC_LTO "Link-time optimisation in Release builds (see the comment above before turning it on)" OFF)
include(CheckIPOSupported)
check_ipo_supported(RESULT _sasc_ipo LANGUAGES CXX)
if(_sasc_ipo AND SASC_LTO)
  set(CMAKE_INTERPROCEDURAL_OPTIMIZATION_RELEASE ON)
endif()

find_package(Eigen3 3.4 NO_MODULE QUIET)
if(NOT Eigen3_FOUND)
  message(FATAL_ERROR "Eigen 3.4 was not found. Install the Debian package: apt-get install libeigen3-dev")
endif()

# Compiler launcher: ccache when it is installed (`make deps` installs it), so that a rebuild of the
# same sources with the same flags in any tree is a cache hit. Nothing depends on it: CI's clean
# clone compiles everything anyway. -DSASC_CCACHE=OFF, or a launcher of your own, turns it off.
option(SASC_CCACHE "Compile through ccache when it is installed" ON)
if(SASC_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(SASC_CCACHE_PROGRAM ccache)
  if(SASC_CCACHE_PROGRAM)
    # Depend mode: ccache hashes the headers the compiler lists (Ninja asks for them with -MD)
    # instead of running the preprocessor first, which cost a tenth of a small unit's build on a miss.
    # The sloppiness lets ccache cache the units that use the tests' precompiled header.
    set(CMAKE_CXX_COMPILER_LAUNCHER
        "${CMAKE_COMMAND};-E;env;CCACHE_DEPEND=true;CCACHE_SLOPPINESS=pch_defines,time_macros,include_file_mtime,include_file_ctime;${SASC_CCACHE_PROGRAM}")
  endif()
endif()

# sasc_add_instances: the solvers compiled once per (plant x piece), one generated unit each.
include(cmake/sasc_instances.cmake)

set(SASC_CORE_SOURCES
  cpp/src/validate.cpp
  cpp/src/cartpole.cpp
  cpp/src/double_pendulum.cpp
  cpp/src/noise.cpp
  cpp/src/step_rule.cpp
  cpp/src/anderson.cpp
  cpp/src/settings.cpp
  cpp/src/memory.cpp
  cpp/src/monte_carlo.cpp
  cpp/src/dynamic_model.cpp
)
# The argument checks and the square-root factor of a covariance (validate.cpp) run once per
# solver set-up, not in the solvers' loops: at -O1 they build in a third of the time (its
# SelfAdjointEigenSolver<MatrixXd> was the Release core's slowest non-template unit, 22 s).
set_source_files_properties(cpp/src/validate.cpp PROPERTIES COMPILE_OPTIONS -O1)
# sasc_add_core(name [<plant>[:<piece>,...]]...): the core library (non-template sources) with the
# solver pieces of the plants given: a plant alone is all of its pieces, plant:piece,piece only
# those (and the pieces they call). With no plant given, every piece of every built-in plant.
function(sasc_add_core name)
  set(specs ${ARGN})
  if(NOT specs)
    set(specs ${SASC_PLANTS})
  endif()
  add_library(${name} STATIC ${SASC_CORE_SOURCES})
  foreach(spec IN LISTS specs)
    string(REPLACE ":" ";" parts "${spec}")
    list(GET parts 0 plant)
    set(pieces "")
    list(LENGTH parts n)
    if(n GREATER 1)
      list(GET parts 1 pieces)
      string(REPLACE "," ";" pieces "${pieces}")
    endif()
    sasc_add_instances(${name} PLANT ${plant} PIECES ${pieces} UNITS units)
    if(SASC_UNITY_INSTANCES)
      set_source_files_properties(${units} PROPERTIES UNITY_GROUP ${plant})
    endif()
  endforeach()
  if(SASC_UNITY_INSTANCES)
    set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
  endif()
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include)
  find_package(Threads REQUIRED)
  target_link_libraries(${name} PUBLIC Eigen3::Eigen Threads::Threads)
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  if(SASC_SANITIZE OR SASC_FUZZ)
    # PUBLIC: the test sources and the fuzz harness that include the headers, and the link, get
    # the same flags.
    # Every UBSan check but object-size (out-of-bounds use of an object whose size the optimiser
    # knows): ASan finds such accesses between objects, and Eigen's index assertions (on in this
    # Debug tree) within one; the check was a quarter of a sanitized unit's build (the cart-pole's
    # unit: 52 s of user time without it, 68-73 s with it).
    set(_flags -fsanitize=address,undefined -fno-sanitize=object-size -fno-omit-frame-pointer -fno-sanitize-recover=all)
    target_compile_options(${name} PUBLIC ${_flags})
    target_link_options(${name} PUBLIC ${_flags})
  endif()
  if(SASC_FUZZ)
    # Edge coverage for libFuzzer, on the core only (the tests that link it get the sanitizer
    # runtime's own coverage hooks, and build a fifth faster without it). Comparison tracing is
    # off here: in Eigen's 4x4 kernels it took 60% of the time, for nothing the fuzzer can use.
    target_compile_options(${name} PRIVATE -fsanitize=fuzzer-no-link -fno-sanitize-coverage=trace-cmp)
  endif()
endfunction()
# Each build holds what its targets use. The Release tree (the Python module, the tests, the
# benchmark, the example) holds every piece of every plant. The sanitizer build holds what the
# GoogleTest suite calls: the double pendulum's SASC and iLQR, everything of the cart-pole and of
# the run-time model; a fuzz build alone, what the fuzz target drives: the cart-pole's SASC and iLQR.
if(SASC_SANITIZE)
  sasc_add_core(sasc_core cartpole double_pendulum:sasc,ilqr dynamic_model)
elseif(SASC_FUZZ)
  sasc_add_core(sasc_core cartpole:sasc,ilqr)
else()
  sasc_add_core(sasc_core)
endif()

if(SASC_BUILD_PYTHON)
  find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core
    cpp/bindings/module.cpp
    cpp/bindings/convert.cpp
    cpp/bindings/gil.cpp
    cpp/bindings/bind_settings.cpp
    cpp/bindings/bind_model.cpp
    cpp/bindings/bind_solvers.cpp
    cpp/bindings/bind_monte_carlo.cpp
    cpp/bindings/plants/cartpole.cpp
    cpp/bindings/plants/double_pendulum.cpp
    cpp/bindings/plants/dynamic_model.cpp
    cpp/bindings/bind_dynamic_model.cpp
  )
  target_link_libraries(_core PRIVATE sasc_core)
  install(TARGETS _core DESTINATION sasc)
endif()

if(SASC_BUILD_BENCH)
  add_executable(sasc_bench bench/bench_main.cpp)
  target_link_libraries(sasc_bench PRIVATE sasc_core)
endif()

if(SASC_BUILD_TESTS)
  find_package(GTest QUIET)
  if(NOT GTest_FOUND)
    message(FATAL_ERROR "GoogleTest was not found. Install the Debian package: apt-get install libgtest-dev")
  endif()
  enable_testing()
  add_executable(sasc_tests
    tests/cpp/test_validate.cpp
    tests/cpp/test_settings.cpp
    tests/cpp/test_cartpole.cpp
    tests/cpp/test_double_pendulum.cpp
    tests/cpp/test_trig.cpp
    tests/cpp/test_noise.cpp
    tests/cpp/test_sasc.cpp
    tests/cpp/test_monte_carlo.cpp
    tests/cpp/test_ilqr.cpp
    tests/cpp/test_boundary.cpp
    tests/cpp/test_dynamic_model.cpp
    tests/cpp/test_bounds_sasc.cpp
    tests/cpp/test_bounds_ilqr.cpp
    tests/cpp/test_mpc.cpp
    tests/cpp/test_util.cpp
  )
  target_link_libraries(sasc_tests PRIVATE sasc_core GTest::gtest GTest::gtest_main)
  # The tests' own code is compiled at -O1 (the last -O wins; the sanitizer build is at -O1
  # already): it checks the core, which the module and the benchmark link as it is compiled; at
  # -O3 the test files took half as long again to build, for nothing they check. Not lower: the
  # inline functions the tests and the core share (Eigen's kernels, the models) are linked from
  # one object, and at -O0 the sanitized suite ran 40 times slower.
  set(SASC_TEST_OPTIMIZE -O1)
  target_compile_options(sasc_tests PRIVATE ${SASC_TEST_OPTIMIZE})
  # The headers most test files include, parsed once for the suite (a precompiled header): they
  # were 1.5-4 s of each test file's build. Each file still includes what it uses.
  target_precompile_headers(sasc_tests PRIVATE
    <gtest/gtest.h> <Eigen/Dense> <functional> <random> <string> <vector>
    ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/sasc/paper.hpp
    ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/sasc/sasc.hpp
    ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/sasc/ilqr.hpp
    ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/sasc/mpc.hpp
    ${CMAKE_CURRENT_SOURCE_DIR}/cpp/include/sasc/monte_carlo.hpp)
  include(GoogleTest)
  gtest_discover_tests(sasc_tests)

  # The sanitizer build (`make sanitize`) leaves out the two targets below: the allocation checks
  # are about the Release hot loops, and the C++ example instantiates the same solver templates
  # once more for its own model. ctest in `make test` runs both.
  if(NOT SASC_SANITIZE)
    # Allocation checks on the Release core itself: the test binary replaces malloc and its
    # siblings with counting ones (tests/cpp/test_no_alloc.cpp), so no second build of the core is
    # needed (a core compiled with Eigen's EIGEN_RUNTIME_NO_MALLOC was one, 8 more units).
    add_executable(sasc_no_alloc_tests tests/cpp/test_no_alloc.cpp)
    target_link_libraries(sasc_no_alloc_tests PRIVATE sasc_core GTest::gtest GTest::gtest_main)
    target_compile_options(sasc_no_alloc_tests PRIVATE ${SASC_TEST_OPTIMIZE})
    gtest_discover_tests(sasc_no_alloc_tests)

    # A model written by a user, in C++ (examples/cpp_model): one header, and the pieces its main()
    # uses (SASC and iLQR, with what they call) compiled by sasc_add_instances.
    add_executable(example_cpp_model examples/cpp_model/pendulum.cpp)
    target_include_directories(example_cpp_model PRIVATE examples/cpp_model)
    sasc_add_instances(example_cpp_model PLANT motor_pendulum TYPE MotorPendulum HEADER pendulum.hpp PIECES sasc ilqr)
    target_link_libraries(example_cpp_model PRIVATE sasc_core)
    # Run as a test (SASC and iLQR must agree): at the tests' optimisation level.
    target_compile_options(example_cpp_model PRIVATE ${SASC_TEST_OPTIMIZE})
    add_test(NAME ExampleCppModel.SascAndIlqrAgree COMMAND example_cpp_model)
  endif()
endif()

if(SASC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SASC_FUZZ needs clang with libFuzzer (apt-get install clang libclang-rt-14-dev; "
                        "configure with -DCMAKE_CXX_COMPILER=clang++), got ${CMAKE_CXX_COMPILER_ID}")
  endif()
  add_executable(sasc_fuzz_config fuzz/fuzz_config.cpp)
  target_link_libraries(sasc_fuzz_config PRIVATE sasc_core)
  # Comparison tracing stays on in the harness: it decodes the bytes.
  target_compile_options(sasc_fuzz_config PRIVATE -fsanitize=fuzzer-no-link)
  target_link_options(sasc_fuzz_config PRIVATE -fsanitize=fuzzer)
endif()
