# The fuzz targets need clang; the test builds them in a folder of their own.
add_test(NAME fuzz_knitout_parser
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh ${CMAKE_BINARY_DIR}/fuzz 20 knitout_fuzzer
                 ${KNITD_SHARED_DIR}/knitout-samples)
set_tests_properties(fuzz_knitout_parser PROPERTIES TIMEOUT 600 LABELS fuzz)
