# Tests: GoogleTest for the engine (C++ internals and invariants), plain C
# for the public header, shell for the program. `ctest` runs them all.
find_package(GTest REQUIRED)

# Engine: conventions, kernels, reinitialisation, the flow's claims.
add_executable(test_engine test_engine.cpp)
target_include_directories(test_engine PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/core)
target_compile_options(test_engine PRIVATE -Wall -Wextra -Wno-deprecated-declarations)
target_link_libraries(test_engine PRIVATE vsi GTest::gtest GTest::gtest_main OpenVDB::openvdb TBB::tbb)
add_test(NAME engine COMMAND test_engine)
set_tests_properties(engine PROPERTIES TIMEOUT 900)

# The public C header, from C only.
add_executable(test_capi test_capi.c)
target_compile_options(test_capi PRIVATE -Wall -Wextra -pedantic)
target_link_libraries(test_capi PRIVATE vsi m)
add_test(NAME capi COMMAND test_capi)
set_tests_properties(capi PROPERTIES TIMEOUT 300)

# ---- the constraint-file reader and the `vsi` program (io/parse.c, io/main.c) ----
# The reader, table-driven, against the real library's validation.
add_executable(test_parse test_parse.c ${CMAKE_SOURCE_DIR}/io/parse.c)
target_include_directories(test_parse PRIVATE ${CMAKE_SOURCE_DIR}/core ${CMAKE_SOURCE_DIR}/io)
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
target_link_libraries(test_io PRIVATE vsi GTest::gtest GTest::gtest_main OpenVDB::openvdb TBB::tbb
                      OpenEXR::OpenEXR)
add_test(NAME io COMMAND test_io)
set_tests_properties(io PROPERTIES TIMEOUT 300)

# ---- optimised kernels against their unoptimised form (issue 5) ----
# The leaf-local band rebuild against the tools::sdfToSdf path, bit for bit,
# for 1 and 2 threads, and under a change of units.
add_executable(test_perf_equiv test_perf_equiv.cpp)
target_include_directories(test_perf_equiv PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/core)
target_compile_options(test_perf_equiv PRIVATE -Wall -Wextra -Wno-deprecated-declarations)
target_link_libraries(test_perf_equiv PRIVATE vsi GTest::gtest GTest::gtest_main OpenVDB::openvdb TBB::tbb)
add_test(NAME perf_equiv COMMAND test_perf_equiv)
set_tests_properties(perf_equiv PROPERTIES TIMEOUT 300)

# ---- COLMAP models and their import (io/colmap.c, issue 15) ----
# A synthetic model written in text and binary: same model, rays through
# known points, the constraint file read back, a table of bad inputs.
# (io/colmap.c is compiled here until the library target takes it.)
add_executable(test_colmap test_colmap.c ${CMAKE_SOURCE_DIR}/io/colmap.c ${CMAKE_SOURCE_DIR}/io/parse.c)
target_include_directories(test_colmap PRIVATE ${CMAKE_SOURCE_DIR}/core ${CMAKE_SOURCE_DIR}/io
                           ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(test_colmap PRIVATE -Wall -Wextra -pedantic)
target_link_libraries(test_colmap PRIVATE vsi m)
add_test(NAME colmap COMMAND test_colmap)
set_tests_properties(colmap PROPERTIES TIMEOUT 120)

# `vsi import colmap` (io/cli/import.c) as a program of its own until it is
# wired into vsi: text = binary model, errors and exit codes, a reconstruction.
add_executable(vsi_import_colmap ${CMAKE_SOURCE_DIR}/io/cli/import.c ${CMAKE_SOURCE_DIR}/io/colmap.c
               ${CMAKE_SOURCE_DIR}/io/parse.c)
target_include_directories(vsi_import_colmap PRIVATE ${CMAKE_SOURCE_DIR}/core ${CMAKE_SOURCE_DIR}/io)
target_compile_definitions(vsi_import_colmap PRIVATE VSI_IMPORT_STANDALONE)
target_compile_options(vsi_import_colmap PRIVATE -Wall -Wextra -pedantic)
target_link_libraries(vsi_import_colmap PRIVATE vsi m)
add_test(NAME colmap_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/colmap_cli_test.sh
         $<TARGET_FILE:vsi_import_colmap> $<TARGET_FILE:test_colmap> $<TARGET_FILE:vsi_cli>)
set_tests_properties(colmap_cli PROPERTIES TIMEOUT 300)
