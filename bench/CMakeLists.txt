# The benchmark harness over grid sizes (issue 5): `make bench` runs it with
# its defaults and regenerates docs/bench.md, bench/results.csv and
# docs/bench.png. It uses the kernel API (narrowband/) and the C API, from
# the static engine (vsi_engine).
add_executable(vsi_bench bench.cpp plot.cpp)
target_include_directories(vsi_bench PRIVATE ${CMAKE_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/core)
target_compile_options(vsi_bench PRIVATE -Wall -Wextra
                       $<$<COMPILE_LANGUAGE:CXX>:-Wno-deprecated-declarations>)
target_compile_definitions(vsi_bench PRIVATE VSI_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_link_libraries(vsi_bench PRIVATE vsi_engine OpenVDB::openvdb TBB::tbb PNG::PNG Threads::Threads m)

# The harness must not rot: run it at a tiny size and check what it writes.
if(VSI_BUILD_TESTS)
  add_test(NAME bench_smoke
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/smoke_test.sh $<TARGET_FILE:vsi_bench>
                   ${CMAKE_CURRENT_BINARY_DIR}/smoke ${CMAKE_SOURCE_DIR}/examples)
  set_tests_properties(bench_smoke PROPERTIES TIMEOUT 300)
endif()
