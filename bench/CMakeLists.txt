# Benchmarks print one JSON object per line on stdout (machine-readable).
add_executable(knitout_bench knitout_bench.cpp)
target_link_libraries(knitout_bench PRIVATE knitd_core)
target_compile_definitions(knitout_bench PRIVATE KNITD_SAMPLES_DIR="${KNITD_SHARED_DIR}/knitout-samples")

add_executable(remesh_bench remesh_bench.cpp)
target_link_libraries(remesh_bench PRIVATE knitd_core)
target_compile_definitions(remesh_bench PRIVATE KNITD_MESHES_DIR="${KNITD_SHARED_DIR}/meshes")

add_executable(transfer_bench transfer_bench.cpp)
target_link_libraries(transfer_bench PRIVATE knitd_core)

add_executable(storage_bench storage_bench.cpp)
target_link_libraries(storage_bench PRIVATE knitd_storage)
