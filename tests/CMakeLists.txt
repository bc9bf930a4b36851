find_package(GTest REQUIRED CONFIG)
include(GoogleTest)

add_executable(knitd_tests
  knitout/parser_test.cpp
  knitout/simulator_errors_test.cpp
  knitout/loop_graph_test.cpp
  knitout/machine_profile_test.cpp
  mesh/mesh_test.cpp
  field/field_test.cpp
  field/time_field_test.cpp
  knitgraph/knitgraph_test.cpp
  remesh/remesh_test.cpp
  trace/traced_yarn_test.cpp
  trace/trace_test.cpp
  asm/face_library_test.cpp
  asm/stitch_mesh_test.cpp
  asm/edit_test.cpp
  asm/texture_test.cpp
  asm/smobj_test.cpp
  schedule/transfer_plan_test.cpp
  schedule/layout_change_test.cpp
  schedule/bind_off_test.cpp
  schedule/compile_test.cpp
  pipeline/pipeline_run_test.cpp)
target_link_libraries(knitd_tests PRIVATE knitd_core knitd_png GTest::gtest_main)
target_compile_definitions(knitd_tests PRIVATE
  KNITD_SAMPLES_DIR="${KNITD_SHARED_DIR}/knitout-samples"
  KNITD_MESHES_DIR="${KNITD_SHARED_DIR}/meshes"
  KNITD_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  KNITD_FACES_DIR="${CMAKE_SOURCE_DIR}/data/faces")
gtest_discover_tests(knitd_tests DISCOVERY_TIMEOUT 60)

# Previews (knitd_preview): pattern views, needle-bed timeline, yarn glTF.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
# The SVG previews are parsed with libxml2 and drawn by librsvg, a renderer
# apart from the one that wrote them, to check they show what the PNG shows.
pkg_check_modules(LIBXML2 REQUIRED IMPORTED_TARGET libxml-2.0)
pkg_check_modules(RSVG REQUIRED IMPORTED_TARGET librsvg-2.0)
find_package(TinyGLTF REQUIRED CONFIG)
add_executable(knitd_preview_tests preview/preview_test.cpp)
target_link_libraries(knitd_preview_tests PRIVATE knitd_preview knitd_core PkgConfig::CAIRO PkgConfig::LIBXML2
                      PkgConfig::RSVG TinyGLTF::TinyGLTF GTest::gtest_main)
target_compile_definitions(knitd_preview_tests PRIVATE
  KNITD_MESHES_DIR="${KNITD_SHARED_DIR}/meshes"
  KNITD_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
gtest_discover_tests(knitd_preview_tests DISCOVERY_TIMEOUT 60)

# knitctl end to end: exit codes and output format.
add_test(NAME knitctl_cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli/knitctl_test.sh
         $<TARGET_FILE:knitctl> ${KNITD_SHARED_DIR}/knitout-samples ${CMAKE_CURRENT_SOURCE_DIR}/data)

add_subdirectory(fuzz)

# storage/ against real SQLite files in temporary directories.
find_package(SQLite3 REQUIRED)
add_executable(knitd_storage_tests storage/storage_test.cpp)
target_link_libraries(knitd_storage_tests PRIVATE knitd_storage SQLite::SQLite3 GTest::gtest_main)
gtest_discover_tests(knitd_storage_tests DISCOVERY_TIMEOUT 60)

# The service with real processes on loopback (knitd, knitd-worker, knitctl):
# kill -9 and restart, idempotency, auth, limits, shop flow, HTTP, drain.
if(KNITD_BUILD_SERVICE)
  find_package(gRPC CONFIG REQUIRED)
  add_executable(reflection_probe service/reflection_probe.cpp)
  target_link_libraries(reflection_probe PRIVATE gRPC::grpc++)
  add_test(NAME knitd_service COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/service/service_test.sh
           ${CMAKE_RUNTIME_OUTPUT_DIRECTORY} ${CMAKE_SOURCE_DIR}/examples)
  set_tests_properties(knitd_service PROPERTIES TIMEOUT 900 RUN_SERIAL TRUE)
endif()

# The storefront page in headless Chromium (tests/browser/).
if(KNITD_BUILD_SERVICE)
  add_subdirectory(browser)
endif()
