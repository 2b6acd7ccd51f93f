cmake_minimum_required(VERSION 3.25)
project(restir_lab VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
option(RESTIR_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(RESTIR_FUZZ "Build the libFuzzer targets in fuzz/ (clang; adds ASan+UBSan+coverage to everything)" OFF)

find_package(embree 3.13 REQUIRED)
find_package(TBB REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(tinyobjloader REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(GTest REQUIRED)
find_package(hwy REQUIRED)
find_package(draco REQUIRED)
find_package(meshoptimizer REQUIRED)
find_library(STB_LIBRARY NAMES stb REQUIRED)

# Warnings and options shared by every target.
add_library(restir_options INTERFACE)
target_compile_options(restir_options INTERFACE -Wall -Wextra -Wno-unused-parameter)
target_compile_definitions(restir_options INTERFACE RESTIR_VERSION="${PROJECT_VERSION}")
if(RESTIR_SANITIZE)
  target_compile_options(restir_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(restir_options INTERFACE -fsanitize=address,undefined)
endif()
# No contraction into FMA: images are the same whatever instruction set the build targets.
# No errno from math functions: lets sqrt vectorise.
target_compile_options(restir_options INTERFACE -ffp-contract=off -fno-math-errno)
# The baseline instruction set. The default runs on any x86-64 CPU of the last
# fifteen years (x86-64-v2: SSE4.2, POPCNT); the SIMD kernels (src/simd) are compiled for every
# Highway target besides and the best the CPU has runs, so a build made on one machine runs at full
# speed on another. `native` builds for this machine's instruction set only.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  set(RESTIR_ARCH_DEFAULT "x86-64-v2")
else()
  set(RESTIR_ARCH_DEFAULT "")
endif()
set(RESTIR_ARCH "${RESTIR_ARCH_DEFAULT}" CACHE STRING "-march= of every build (x86-64-v2: portable; native: this machine only; on x86-64 at least x86-64-v2)")
# Every build type (the sanitizer and debug builds too): the kernels need a SIMD baseline.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64" AND (NOT RESTIR_ARCH OR RESTIR_ARCH STREQUAL "x86-64"))
  message(FATAL_ERROR "RESTIR_ARCH=${RESTIR_ARCH}: the SIMD kernels need at least x86-64-v2 (SSE4) as the baseline")
endif()
if(RESTIR_ARCH)
  target_compile_options(restir_options INTERFACE -march=${RESTIR_ARCH})
endif()
# On 64-bit ARM the kernels run on NEON: they hold vectors in arrays, which SVE's sizeless
# vector types cannot be (scripts/arm64-check.sh builds for ARM and tests there under QEMU).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "aarch64|arm64")
  target_compile_definitions(restir_options INTERFACE "HWY_DISABLED_TARGETS=(HWY_SVE|HWY_SVE2|HWY_SVE_256|HWY_SVE2_128)")
endif()
if(RESTIR_ARCH STREQUAL "native")
  # This machine only: the kernels for its own instruction set, no dispatch.
  target_compile_definitions(restir_options INTERFACE HWY_COMPILE_ONLY_STATIC=1)
endif()
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  target_compile_options(restir_options INTERFACE -O3)
  # Loops that vectorise in the AVX-512 kernels use full 512-bit vectors (GCC's tuning for such
  # CPUs prefers 256 bits). No effect on other instruction sets; the same images.
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-mprefer-vector-width=512 RESTIR_HAVE_VECTOR_WIDTH_512)
  if(RESTIR_HAVE_VECTOR_WIDTH_512)
    target_compile_options(restir_options INTERFACE -mprefer-vector-width=512)
  endif()
  # Zeroing a small object (a candidate source's Local at every shading point, the stage
  # loops' per-block state) in SSE stores up to 256 bytes and by a call to memset past that:
  # GCC's generic tuning uses `rep stosq` from about 128 bytes, which costs tens of cycles to
  # start (about 3% of a `restir` frame and 6% of a `restir-bvh` one on `city`, on AMD Zen 5).
  # x86 GCC only; elsewhere the check fails and the compiler's own choice stands.
  check_cxx_compiler_flag(-mmemset-strategy=vector_loop:256:noalign,libcall:-1:noalign RESTIR_HAVE_MEMSET_STRATEGY)
  if(RESTIR_HAVE_MEMSET_STRATEGY)
    target_compile_options(restir_options INTERFACE -mmemset-strategy=vector_loop:256:noalign,libcall:-1:noalign)
  endif()
endif()

# The library: everything but the CLI entry point.
file(GLOB_RECURSE RESTIR_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/*.cpp)
list(FILTER RESTIR_SOURCES EXCLUDE REGEX ".*/src/cli/main\\.cpp$")
list(FILTER RESTIR_SOURCES EXCLUDE REGEX ".*/src/python/.*")
add_library(restir_lib STATIC ${RESTIR_SOURCES})
# The Highway kernels include themselves once per target (foreach_target.h): never merged into
# a unity build's combined sources (-DCMAKE_UNITY_BUILD=ON, which the sanitizer builds use).
file(GLOB RESTIR_SIMD_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/simd/*.cpp)
set_source_files_properties(${RESTIR_SIMD_SOURCES} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_include_directories(restir_lib PUBLIC ${CMAKE_SOURCE_DIR}/src /usr/include/stb)
target_link_libraries(restir_lib PUBLIC restir_options embree TBB::tbb OpenEXR::OpenEXR
  tinyobjloader::tinyobjloader TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json CLI11::CLI11
  fmt::fmt hwy::hwy draco::draco meshoptimizer::meshoptimizer ${STB_LIBRARY})
target_compile_definitions(restir_lib PUBLIC RESTIR_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(restir src/cli/main.cpp)
target_link_libraries(restir PRIVATE restir_lib)

# The Python API (restirlab._core, nanobind). On when scikit-build-core builds the wheel (the
# README's set-up does, into .venv) or with -DRESTIR_PYTHON=ON and nanobind importable.
option(RESTIR_PYTHON "Build the Python module restirlab._core (nanobind)" ${SKBUILD})
if(RESTIR_PYTHON)
  set_target_properties(restir_lib PROPERTIES POSITION_INDEPENDENT_CODE ON)
  find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)
  if(NOT nanobind_DIR)
    execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir OUTPUT_STRIP_TRAILING_WHITESPACE
                    OUTPUT_VARIABLE nanobind_DIR)
  endif()
  find_package(nanobind CONFIG REQUIRED)
  nanobind_add_module(_core NB_STATIC src/python/restirlab_module.cpp)
  target_link_libraries(_core PRIVATE restir_lib)
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python/restirlab)
  install(TARGETS _core LIBRARY DESTINATION restirlab COMPONENT python)
endif()

# Tests: one GoogleTest binary over tests/*.cpp.
enable_testing()
file(GLOB RESTIR_TESTS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/*.cpp)
add_executable(restir_tests ${RESTIR_TESTS})
target_link_libraries(restir_tests PRIVATE restir_lib GTest::gtest GTest::gtest_main)
target_compile_definitions(restir_tests PRIVATE RESTIR_BINARY="$<TARGET_FILE:restir>")
add_dependencies(restir_tests restir)
include(GoogleTest)
gtest_discover_tests(restir_tests DISCOVERY_TIMEOUT 60)

# --- reliability (fuzz) ---
# RESTIR_FUZZ: libFuzzer targets over the scene loaders (fuzz/*.cpp); needs clang. Everything is
# compiled with coverage instrumentation and ASan+UBSan (UB aborts, so it is a finding).
# RESTIR_TSAN: ThreadSanitizer build of everything (used by scripts/reliability.sh, build-tsan).
# Both carry line tables only (-g1, after the build type's -g): all a sanitizer's report needs,
# and a sixth less compile time than full debug information (CI builds both).
option(RESTIR_TSAN "Build with ThreadSanitizer" OFF)
if(RESTIR_TSAN)
  if(RESTIR_SANITIZE OR RESTIR_FUZZ)
    message(FATAL_ERROR "RESTIR_TSAN cannot be combined with RESTIR_SANITIZE or RESTIR_FUZZ")
  endif()
  target_compile_options(restir_options INTERFACE -fsanitize=thread -fno-omit-frame-pointer -g1)
  target_link_options(restir_options INTERFACE -fsanitize=thread)
endif()
if(RESTIR_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "RESTIR_FUZZ needs clang (configure with -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang)")
  endif()
  target_compile_options(restir_options INTERFACE -fsanitize=fuzzer-no-link,address,undefined
    -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g1)
  target_link_options(restir_options INTERFACE -fsanitize=address,undefined)
  foreach(fuzz_target fuzz_scene_json fuzz_obj fuzz_gltf)
    add_executable(${fuzz_target} ${CMAKE_SOURCE_DIR}/fuzz/${fuzz_target}.cpp)
    target_link_libraries(${fuzz_target} PRIVATE restir_lib)
    target_link_options(${fuzz_target} PRIVATE -fsanitize=fuzzer)
  endforeach()
endif()
# --- end reliability ---
