# The libFuzzer targets (issue 6): a small project of its own, built with
# clang, that compiles only what the targets need:
#
#   fuzz_parse   io/parse.c + core/problem.cpp (the reader and the validation behind
#                vsi_add_*), as the library vsi_fuzz_problem
#   fuzz_api     core/{problem,api,solver}.cpp, instrumented; core/hull.cpp and
#                narrowband/*.cpp plainly at -O0, linked but never run (vsi_solve is
#                reached for its setup only); the io/ writers are not built
#   make_api_seeds  plain C, no sanitizers: seed programs from examples/*.txt
#   fuzz_colmap  io/colmap.c + io/parse.c + core/problem.cpp (COLMAP models, highlights)
#   make_colmap_seeds  plain C: the synthetic model of tests/colmap_synth.h
#   fuzz_image   io/image.cpp + png.cpp + highlights.c + masks.c (the image reader: PNG,
#                JPEG, EXR; the highlight detector; the mask contours), also linked
#                by fuzz_colmap (--masks)
#   make_image_seeds  plain C: small PNGs and a JPEG
#
# What the targets run is compiled with -fsanitize=fuzzer-no-link,address,undefined;
# OpenVDB, TBB and the C/C++ runtimes are the system's, uninstrumented.
#
#   cmake -S tests/fuzz -B build-fuzz -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++
#   cmake --build build-fuzz -j2
#
# tests/fuzz/run.sh (make fuzz) does this and runs the targets.
cmake_minimum_required(VERSION 3.18)
project(vsi_fuzz LANGUAGES C CXX)

if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang" OR NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "libFuzzer needs clang: configure with -DCMAKE_C_COMPILER=clang "
                      "-DCMAKE_CXX_COMPILER=clang++")
endif()

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
# Flags are ours alone: no build type adds -O3/-DNDEBUG on top.
set(CMAKE_BUILD_TYPE "" CACHE STRING "" FORCE)

get_filename_component(VSI_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)

list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB /usr/lib/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
find_package(TBB REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(PNG REQUIRED)
find_package(JPEG REQUIRED)

# UBSan findings are not recoverable here: the first one aborts and libFuzzer
# saves the input, as for an ASan report.
set(VSI_FUZZ_FLAGS -O1 -gline-tables-only -fno-omit-frame-pointer
    -fsanitize=address,undefined -fno-sanitize-recover=undefined)
set(VSI_FUZZ_LINK -fsanitize=fuzzer,address,undefined)

# The constraint-file reader and the validation behind vsi_add_* /
# vsi_set_param that it calls: libvsi's files, compiled here instrumented.
add_library(vsi_fuzz_problem STATIC ${VSI_ROOT}/core/problem.cpp ${VSI_ROOT}/io/parse.c
            ${VSI_ROOT}/io/message.c)
# vsi_solve and the solver's setup (domain, voxel size, memory estimate): run
# by fuzz_api, instrumented.
add_library(vsi_fuzz_engine STATIC ${VSI_ROOT}/core/api.cpp ${VSI_ROOT}/core/solver.cpp)
foreach(lib vsi_fuzz_problem vsi_fuzz_engine)
  target_include_directories(${lib} PUBLIC ${VSI_ROOT}/core PRIVATE ${VSI_ROOT})
  target_compile_options(${lib} PRIVATE ${VSI_FUZZ_FLAGS} -fsanitize=fuzzer-no-link
                         -Wno-deprecated-declarations)
  target_link_libraries(${lib} PUBLIC OpenVDB::openvdb TBB::tbb Threads::Threads)
endforeach()
# The kernels the solver links, and the solver's helpers used after the
# memory estimate (step settings, initial surface, summary). fuzz_api never
# runs them (every vsi_solve it makes is refused at the memory estimate, and
# the target aborts if one is not), so they are compiled plainly at -O0 to
# keep the build short.
add_library(vsi_fuzz_kernels STATIC
  ${VSI_ROOT}/core/hull.cpp
  ${VSI_ROOT}/core/step_settings.cpp
  ${VSI_ROOT}/core/initial_surface.cpp
  ${VSI_ROOT}/core/summary.cpp
  ${VSI_ROOT}/narrowband/flow.cpp
  ${VSI_ROOT}/narrowband/bending.cpp
  ${VSI_ROOT}/narrowband/reinit.cpp
  ${VSI_ROOT}/narrowband/rays.cpp
  ${VSI_ROOT}/narrowband/init.cpp
)
target_include_directories(vsi_fuzz_kernels PUBLIC ${VSI_ROOT}/core PRIVATE ${VSI_ROOT})
target_compile_options(vsi_fuzz_kernels PRIVATE -O0 -Wno-deprecated-declarations)
target_link_libraries(vsi_fuzz_kernels PUBLIC OpenVDB::openvdb TBB::tbb Threads::Threads)
target_link_libraries(vsi_fuzz_engine PUBLIC vsi_fuzz_kernels)

add_executable(fuzz_parse fuzz_parse.c)
target_link_libraries(fuzz_parse PRIVATE vsi_fuzz_problem m)

add_executable(fuzz_api fuzz_api.c)
target_link_libraries(fuzz_api PRIVATE vsi_fuzz_engine vsi_fuzz_problem m)

foreach(t fuzz_parse fuzz_api)
  target_compile_options(${t} PRIVATE ${VSI_FUZZ_FLAGS} -fsanitize=fuzzer -Wall -Wextra)
  target_link_options(${t} PRIVATE ${VSI_FUZZ_LINK})
  set_target_properties(${t} PROPERTIES LINKER_LANGUAGE CXX)
endforeach()

add_executable(make_api_seeds make_api_seeds.c)
target_compile_options(make_api_seeds PRIVATE -O1 -Wall -Wextra)

# The image reader, the highlight detector and the mask contours (issue 15).
add_library(vsi_fuzz_image STATIC ${VSI_ROOT}/io/image.cpp ${VSI_ROOT}/io/png.cpp
            ${VSI_ROOT}/io/highlights.c
            ${VSI_ROOT}/io/masks.c ${VSI_ROOT}/io/message.c)
target_include_directories(vsi_fuzz_image PUBLIC ${VSI_ROOT}/core ${VSI_ROOT})
target_compile_options(vsi_fuzz_image PRIVATE ${VSI_FUZZ_FLAGS} -fsanitize=fuzzer-no-link)
target_link_libraries(vsi_fuzz_image PUBLIC OpenEXR::OpenEXR OpenVDB::openvdb PNG::PNG JPEG::JPEG m)

add_executable(fuzz_image fuzz_image.c)
target_link_libraries(fuzz_image PRIVATE vsi_fuzz_image m)
target_compile_options(fuzz_image PRIVATE ${VSI_FUZZ_FLAGS} -fsanitize=fuzzer -Wall -Wextra)
target_link_options(fuzz_image PRIVATE ${VSI_FUZZ_LINK})
set_target_properties(fuzz_image PROPERTIES LINKER_LANGUAGE CXX)

add_executable(make_image_seeds make_image_seeds.c)
target_compile_options(make_image_seeds PRIVATE -O1 -Wall -Wextra)
target_link_libraries(make_image_seeds PRIVATE PNG::PNG JPEG::JPEG m)

# The COLMAP readers (text and binary) and the highlights file (issue 15).
add_executable(fuzz_colmap fuzz_colmap.c ${VSI_ROOT}/io/colmap.c ${VSI_ROOT}/io/parse.c)
target_include_directories(fuzz_colmap PRIVATE ${VSI_ROOT}/core ${VSI_ROOT}/tests ${VSI_ROOT})
target_link_libraries(fuzz_colmap PRIVATE vsi_fuzz_problem vsi_fuzz_image m)
target_compile_options(fuzz_colmap PRIVATE ${VSI_FUZZ_FLAGS} -fsanitize=fuzzer -Wall -Wextra)
target_link_options(fuzz_colmap PRIVATE ${VSI_FUZZ_LINK})
set_target_properties(fuzz_colmap PROPERTIES LINKER_LANGUAGE CXX)

add_executable(make_colmap_seeds make_colmap_seeds.c)
target_include_directories(make_colmap_seeds PRIVATE ${VSI_ROOT}/tests)
target_compile_options(make_colmap_seeds PRIVATE -O1 -Wall -Wextra)
target_link_libraries(make_colmap_seeds PRIVATE m)
