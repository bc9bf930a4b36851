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

# Load on a running knitd (bench/service_bench.sh starts one).
if(KNITD_BUILD_SERVICE)
  find_package(CLI11 REQUIRED CONFIG)
  add_executable(service_bench service_bench.cpp)
  target_link_libraries(service_bench PRIVATE knitd_proto CLI11::CLI11)
endif()
