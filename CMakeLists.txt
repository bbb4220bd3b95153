cmake_minimum_required(VERSION 3.24) # $<LINK_LIBRARY:WHOLE_ARCHIVE>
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
find_package(JPEG REQUIRED)
find_package(Threads REQUIRED)

if(VSI_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  if(CMAKE_C_COMPILER_ID MATCHES "Clang")
    # The C programs run libvsi's C++ code: clang links UBSan's C++ part (the
    # vptr check's handlers) only into C++ links unless asked to.
    add_link_options("$<$<LINK_LANGUAGE:C>:-fsanitize-link-c++-runtime;-lstdc++>")
  endif()
endif()

set(VSI_WARNINGS -Wall -Wextra)
# OpenVDB's headers trip -Wextra in a few places we cannot fix; keep ours clean.
set(VSI_CXX_QUIET -Wno-deprecated-declarations)

# ---- the engine: every translation unit once, a static PIC library ----------
# core/ (problem, solve, result), narrowband/ (the kernels) and io/ (formats,
# writers, the constraint-file reader, COLMAP models). The C++ tests and bench
# link it for the internals; everything else links libvsi.so.
add_library(vsi_engine STATIC
  core/api.cpp
  core/problem.cpp
  core/solver.cpp
  core/hull.cpp
  core/step_settings.cpp
  core/summary.cpp
  core/initial_surface.cpp
  narrowband/flow.cpp
  narrowband/bending.cpp
  narrowband/reinit.cpp
  narrowband/rays.cpp
  narrowband/init.cpp
  io/files.cpp
  io/vdb_io.cpp
  io/mesh.cpp
  io/render.cpp
  io/png.cpp
  io/report.cpp
  io/parse.c
  io/message.c
  io/colmap.c
  io/image.cpp
  io/highlights.c
  io/masks.c
)
target_include_directories(vsi_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core
                                      PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(vsi_engine PRIVATE ${VSI_WARNINGS} ${VSI_CXX_QUIET})
target_link_libraries(vsi_engine PUBLIC OpenVDB::openvdb TBB::tbb OpenEXR::OpenEXR PNG::PNG
                      JPEG::JPEG Threads::Threads m)
# Not built with -fvisibility=hidden: OpenVDB's header templates then get
# hidden copies beside libopenvdb's exported ones, and openvdb::initialize()
# crashes in an executable linking this library (test_io). libvsi.so exports
# only vsi_* through core/vsi.map instead.

# ---- libvsi.so: the engine behind the C header, nothing compiled again ------
add_library(vsi SHARED core/vsi.h)
target_include_directories(vsi PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/core)
target_link_libraries(vsi PRIVATE "$<LINK_LIBRARY:WHOLE_ARCHIVE,vsi_engine>")
set_target_properties(vsi PROPERTIES LINKER_LANGUAGE CXX VERSION ${PROJECT_VERSION} SOVERSION 0
                      BUILD_RPATH ${CMAKE_CURRENT_BINARY_DIR})
# Only the C API (vsi_*, VSI_API in vsi.h) leaves libvsi.so: OpenVDB and
# standard-library template instances stay local.
target_link_options(vsi PRIVATE -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/core/vsi.map)
set_property(TARGET vsi APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/vsi.map)

# ---- the program, in C against vsi.h only ------------------------------------
add_executable(vsi_cli
  io/cli/main.c
  io/cli/errors.c
  io/cli/json.c
  io/cli/staging.c
  io/cli/options.c
  io/cli/progress.c
  io/cli/summary.c
  io/cli/reconstruct.c
  io/cli/demo.c
  io/cli/render.c
  io/cli/info.c
  io/cli/import.c
  io/cli/highlights.c
)
set_target_properties(vsi_cli PROPERTIES OUTPUT_NAME vsi)
target_include_directories(vsi_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/core)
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

# ---- install: the library, its header, the Python module (io/python) -------
include(GNUInstallDirs)
install(TARGETS vsi LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(FILES core/vsi.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
add_subdirectory(io/python)
