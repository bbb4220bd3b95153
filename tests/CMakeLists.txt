# Tests: GoogleTest for the engine (C++ internals and invariants; they link
# the static vsi_engine), plain C for the public header against libvsi.so,
# shell for the program. `ctest` runs them all.
find_package(GTest REQUIRED)

# Engine: conventions, kernels, reinitialisation, the flow's claims.
add_executable(test_engine test_engine.cpp)
target_include_directories(test_engine PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/core)
target_compile_options(test_engine PRIVATE -Wall -Wextra -Wno-deprecated-declarations)
target_link_libraries(test_engine PRIVATE vsi_engine GTest::gtest GTest::gtest_main OpenVDB::openvdb TBB::tbb)
add_test(NAME engine COMMAND test_engine)
set_tests_properties(engine PROPERTIES TIMEOUT 900)

# The public C header, from C only.
add_executable(test_capi test_capi.c)
target_compile_options(test_capi PRIVATE -Wall -Wextra -pedantic)
target_link_libraries(test_capi PRIVATE vsi m)
add_test(NAME capi COMMAND test_capi)
set_tests_properties(capi PROPERTIES TIMEOUT 300)

# ---- the constraint-file reader and the `vsi` program (io/parse.c, io/cli/) ----
# The reader, table-driven, against the real library's validation.
add_executable(test_parse test_parse.c)
target_compile_options(test_parse PRIVATE -Wall -Wextra -pedantic)
target_link_libraries(test_parse PRIVATE vsi m)
add_test(NAME parse COMMAND test_parse)
set_tests_properties(parse PROPERTIES TIMEOUT 120)

# The program end to end: usage errors, help, versions, signals, outputs.
add_test(NAME cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh
         $<TARGET_FILE:vsi_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(cli PROPERTIES TIMEOUT 900)

# Byte-identical outputs with 1 and 2 threads and across runs (cmp of every
# output; the .vdb's content-derived UUID; --timings).
add_test(NAME determinism COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/determinism_test.sh
         $<TARGET_FILE:vsi_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(determinism PROPERTIES TIMEOUT 300)

# ---- the outputs (io/vdb_io, mesh, render, report) and the hull (core/hull) ----
# Writers fed a hand-built result (a level-set sphere, constraints, residuals):
# .vdb round trip and vdb_print, closed/oriented meshes and hull clipping,
# PNG/EXR size, content and thread-count independence, report JSON (python3).
add_executable(test_io test_io.cpp)
target_include_directories(test_io PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/core)
target_compile_options(test_io PRIVATE -Wall -Wextra -Wno-deprecated-declarations)
target_link_libraries(test_io PRIVATE vsi_engine GTest::gtest GTest::gtest_main OpenVDB::openvdb TBB::tbb
                      OpenEXR::OpenEXR)
add_test(NAME io COMMAND test_io)
set_tests_properties(io PROPERTIES TIMEOUT 300)

# ---- optimised kernels against their unoptimised form (issue 5) ----
# The leaf-local band rebuild against the tools::sdfToSdf path, bit for bit,
# for 1 and 2 threads, and under a change of units.
add_executable(test_perf_equiv test_perf_equiv.cpp)
target_include_directories(test_perf_equiv PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/core)
target_compile_options(test_perf_equiv PRIVATE -Wall -Wextra -Wno-deprecated-declarations)
target_link_libraries(test_perf_equiv PRIVATE vsi_engine GTest::gtest GTest::gtest_main OpenVDB::openvdb TBB::tbb)
add_test(NAME perf_equiv COMMAND test_perf_equiv)
set_tests_properties(perf_equiv PROPERTIES TIMEOUT 300)

# ---- the Python module and the Blender add-on (io/python, io/blender) ----
# The module against the built library and program (same .vdb bytes as
# `vsi reconstruct`), and its argument checks fuzzed; Debian's python3, unittest.
# Not under VSI_SANITIZE: a plain python3 cannot load an ASan-built libvsi.
if(NOT VSI_SANITIZE)
add_executable(py_layout python/layout.c)  # vsi.h's struct layouts, against the ctypes ones
target_link_libraries(py_layout PRIVATE vsi)
set(VSI_PY_ENV "VSI_LIBRARY=$<TARGET_FILE:vsi>" "PYTHONPATH=${CMAKE_SOURCE_DIR}/io/python"
    "VSI_LAYOUT=$<TARGET_FILE:py_layout>"
    "VSI_CLI=$<TARGET_FILE:vsi_cli>" "VSI_SOURCE_DIR=${CMAKE_SOURCE_DIR}" "PYTHONDONTWRITEBYTECODE=1")
add_test(NAME python COMMAND python3 -m unittest -v test_vsi
         WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/python)
add_test(NAME python_args COMMAND python3 -m unittest -v test_args
         WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/python)
set_tests_properties(python python_args PROPERTIES ENVIRONMENT "${VSI_PY_ENV}" TIMEOUT 600)
# The add-on in a headless Blender (skipped, "SKIPPED", where blender is not on PATH).
add_test(NAME blender COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/blender/run.sh
         $<TARGET_FILE:vsi> $<TARGET_FILE:vsi_cli> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/blender_test)
set_tests_properties(blender PROPERTIES TIMEOUT 300 SKIP_REGULAR_EXPRESSION "SKIPPED")
endif()

# ---- COLMAP models and their import (io/colmap.c, issue 15) ----
# A synthetic model written in text and binary: same model, rays through
# known points, the constraint file read back, a table of bad inputs.
add_executable(test_colmap test_colmap.c)
target_include_directories(test_colmap PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(test_colmap PRIVATE -Wall -Wextra -pedantic)
target_link_libraries(test_colmap PRIVATE vsi m)
add_test(NAME colmap COMMAND test_colmap)
set_tests_properties(colmap PROPERTIES TIMEOUT 120)

# Photographs (io/highlights.c, io/masks.c, io/image.cpp): a glossy sphere
# rendered from known cameras; highlights within 1 px of the truth, mask
# contours' normals within 1 degree, bad images and masks with their messages.
add_executable(test_photos test_photos.c)
target_include_directories(test_photos PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(test_photos PRIVATE -Wall -Wextra)
target_link_libraries(test_photos PRIVATE vsi PNG::PNG JPEG::JPEG m)
add_test(NAME photos COMMAND test_photos)
set_tests_properties(photos PROPERTIES TIMEOUT 300)
# `vsi highlights` and `vsi import colmap --masks` on that photo set, end to end.
add_test(NAME photos_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/photos_cli_test.sh
         $<TARGET_FILE:vsi_cli> $<TARGET_FILE:test_photos>)
set_tests_properties(photos_cli PROPERTIES TIMEOUT 900) # 7 s; 34 s under the sanitizers (clean-clone .ci/run, 2026-12-18)

# `vsi import colmap` (io/cli/import.c): text = binary model, errors and exit
# codes, a reconstruction of the imported file.
add_test(NAME colmap_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/colmap_cli_test.sh
         $<TARGET_FILE:vsi_cli> $<TARGET_FILE:test_colmap>)
set_tests_properties(colmap_cli PROPERTIES TIMEOUT 300)

# One brace style (.clang-format): the engine's and the program's sources as
# `make format` leaves them. Needs Debian 12's clang-format (14): another
# version formats differently, so the test is only made when that one is there.
find_program(VSI_CLANG_FORMAT NAMES clang-format-14 clang-format)
if(VSI_CLANG_FORMAT)
  execute_process(COMMAND ${VSI_CLANG_FORMAT} --version OUTPUT_VARIABLE VSI_CLANG_FORMAT_VERSION)
  if(VSI_CLANG_FORMAT_VERSION MATCHES "version 14\\.")
    add_test(NAME format COMMAND make -s -C ${CMAKE_SOURCE_DIR} format-check
             CLANG_FORMAT=${VSI_CLANG_FORMAT})
    set_tests_properties(format PROPERTIES TIMEOUT 120)
  endif()
endif()
