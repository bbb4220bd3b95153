cmake_minimum_required(VERSION 3.18)
project(vsi VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: the flow is numerics-heavy and Debug is ~10x slower.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(VSI_BUILD_TESTS "Build the test suite" ON)
option(VSI_SANITIZE "Build with AddressSanitizer + UBSan" OFF)
option(VSI_BUILD_BENCH "Build the benchmark and accuracy tools (bench/)" ON)

list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB /usr/lib/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
find_package(TBB REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(PNG REQUIRED)
find_package(Threads REQUIRED)

if(VSI_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

set(VSI_WARNINGS -Wall -Wextra)
# OpenVDB's headers trip -Wextra in a few places we cannot fix; keep ours clean.
set(VSI_CXX_QUIET -Wno-deprecated-declarations)

# ---- the engine (C++17 behind the C header) --------------------------------
add_library(vsi SHARED
  core/api.cpp
  core/problem.cpp
  core/solver.cpp
  core/hull.cpp
  core/step_settings.cpp
  core/summary.cpp
  core/initial_surface.cpp
  narrowband/flow.cpp
  narrowband/reinit.cpp
  narrowband/rays.cpp
  narrowband/init.cpp
  io/vdb_io.cpp
  io/mesh.cpp
  io/render.cpp
  io/report.cpp
)
target_include_directories(vsi PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core
                               PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(vsi PRIVATE ${VSI_WARNINGS} ${VSI_CXX_QUIET})
target_link_libraries(vsi PRIVATE OpenVDB::openvdb TBB::tbb OpenEXR::OpenEXR PNG::PNG Threads::Threads)
set_target_properties(vsi PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION 0
                      BUILD_RPATH ${CMAKE_CURRENT_BINARY_DIR})

# ---- the program, in C against vsi.h only ------------------------------------
add_executable(vsi_cli io/main.c io/parse.c)
set_target_properties(vsi_cli PROPERTIES OUTPUT_NAME vsi)
target_include_directories(vsi_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/core ${CMAKE_CURRENT_SOURCE_DIR}/io)
target_compile_options(vsi_cli PRIVATE ${VSI_WARNINGS})
target_link_libraries(vsi_cli PRIVATE vsi m Threads::Threads)
target_compile_definitions(vsi_cli PRIVATE VSI_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# ---- the embedding example (C) -------------------------------------------------
add_executable(embed examples/embed.c)
target_compile_options(embed PRIVATE ${VSI_WARNINGS})
target_link_libraries(embed PRIVATE vsi m)

if(VSI_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(VSI_BUILD_BENCH)
  # The benchmark harness over grid sizes (issue 5): vsi_bench, `make bench`.
  add_subdirectory(bench)

  # Accuracy against analytic ground truth (issue 4): vsi_scene, vsi_score, `make accuracy`.
  add_subdirectory(bench/accuracy)
endif()
