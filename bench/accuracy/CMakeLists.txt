# Accuracy against analytic ground truth (issue 4): the scene generator, the
# scorer, and the tests of what docs/accuracy.md claims. `make accuracy`
# (the top Makefile) runs experiments.sh, which regenerates docs/accuracy.md
# and its pictures.
add_library(vsi_acc_shapes STATIC shapes.cpp observe.cpp truth_surface.cpp result_surface.cpp)
target_include_directories(vsi_acc_shapes PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(vsi_acc_shapes PRIVATE ${VSI_WARNINGS} ${VSI_CXX_QUIET})
target_link_libraries(vsi_acc_shapes PUBLIC OpenVDB::openvdb TBB::tbb)

# vsi_scene: shapes, cameras, lights -> a constraint file and the truth; the
# cameras as photographs (photo.cpp: a COLMAP model, images, masks), whose
# PNGs come from io/png.cpp (in vsi_engine).
add_executable(vsi_scene scene.cpp photo.cpp)
target_include_directories(vsi_scene PRIVATE ${CMAKE_SOURCE_DIR}/io)
target_compile_options(vsi_scene PRIVATE ${VSI_WARNINGS} ${VSI_CXX_QUIET})
target_link_libraries(vsi_scene PRIVATE vsi_acc_shapes vsi_engine)

# vsi_score: a result (.vdb or mesh) and the records against the truth. It
# reads the constraint file with the library's reader (vsi_parse_file), so
# every record's normal is the library's (eq. 1, eq. 2), and takes the
# region of interest from core/hull.
add_executable(vsi_score score.cpp)
target_include_directories(vsi_score PRIVATE ${CMAKE_SOURCE_DIR}/core)
target_compile_options(vsi_score PRIVATE ${VSI_WARNINGS} ${VSI_CXX_QUIET})
target_link_libraries(vsi_score PRIVATE vsi_acc_shapes vsi_engine m)

# vsi_rbf: the oracle's Hermite RBF (vsi_score --oracle) as a level set,
# the reference row of docs/accuracy.md. Eigen (header-only, libeigen3-dev)
# is needed for it alone: without it the rest builds.
find_package(Eigen3 3.3 QUIET NO_MODULE)
if(TARGET Eigen3::Eigen)
  add_executable(vsi_rbf rbf.cpp)
  target_compile_options(vsi_rbf PRIVATE ${VSI_WARNINGS} ${VSI_CXX_QUIET})
  target_link_libraries(vsi_rbf PRIVATE vsi_acc_shapes Eigen3::Eigen)
else()
  message(STATUS "Eigen3 not found: no vsi_rbf (the oracle row of make accuracy)")
endif()

if(VSI_BUILD_TESTS)
  set(ACC_ARGS $<TARGET_FILE:vsi_scene> $<TARGET_FILE:vsi_score> $<TARGET_FILE:vsi_cli>)
  # The generator's records are exact on noiseless scenes.
  add_test(NAME accuracy_generator
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_generator.sh ${ACC_ARGS})
  # The scorer: ~0 on the truth (level set and mesh), the right error on a
  # shifted sphere.
  add_test(NAME accuracy_scorer
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_scorer.sh ${ACC_ARGS})
  # The paper's claims at reduced sizes, thresholds from measured values
  # (docs/accuracy.md).
  add_test(NAME accuracy_claims
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/claims.sh test ${ACC_ARGS})
  # The cameras as a COLMAP model: vsi import colmap gives back the
  # generator's records and the same reconstruction.
  add_test(NAME accuracy_photos
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_photos.sh ${ACC_ARGS})
  set_tests_properties(accuracy_generator accuracy_scorer PROPERTIES TIMEOUT 120 LABELS accuracy)
  # examples/photos is what make.sh makes, and its README's commands recover
  # the object.
  add_test(NAME photos_example
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_photo_example.sh ${ACC_ARGS})
  set_tests_properties(accuracy_photos photos_example PROPERTIES TIMEOUT 300 LABELS accuracy)
  if(TARGET vsi_rbf)
    # The study's scenes at 48 across: the truth scores ~0, the oracle's RBF
    # as accurate as measured (docs/accuracy.md's reference row).
    add_test(NAME accuracy_oracle
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_oracle.sh $<TARGET_FILE:vsi_scene>
                     $<TARGET_FILE:vsi_score> $<TARGET_FILE:vsi_rbf>)
    set_tests_properties(accuracy_oracle PROPERTIES TIMEOUT 120 LABELS accuracy)
  endif()
  set_tests_properties(accuracy_claims PROPERTIES TIMEOUT 400 LABELS accuracy)
endif()
