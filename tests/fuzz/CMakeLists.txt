# The fuzz targets need clang; the test builds them in a folder of their own.
add_test(NAME fuzz_knitout_parser
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh ${CMAKE_BINARY_DIR}/fuzz 20 knitout_fuzzer
                 ${KNITD_SHARED_DIR}/knitout-samples ${CMAKE_CURRENT_SOURCE_DIR}/knitout-regressions)
set_tests_properties(fuzz_knitout_parser PROPERTIES TIMEOUT 600 LABELS fuzz)
add_test(NAME fuzz_mesh_readers
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh ${CMAKE_BINARY_DIR}/fuzz 20 mesh_fuzzer
                 ${CMAKE_CURRENT_SOURCE_DIR}/mesh-seeds)
# Both fuzz tests build in the same folder: run them one after the other.
set_tests_properties(fuzz_mesh_readers PROPERTIES TIMEOUT 600 LABELS fuzz DEPENDS fuzz_knitout_parser RESOURCE_LOCK fuzz_build)
set_tests_properties(fuzz_knitout_parser PROPERTIES RESOURCE_LOCK fuzz_build)
