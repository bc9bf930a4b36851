# knitd_workers: running design and compile tasks (worker.hpp), over the Store
# in-process or over gRPC (remote_source.hpp, in knitd_worker_remote).
add_library(knitd_workers STATIC worker.cpp previews.cpp)
target_link_libraries(knitd_workers PUBLIC knitd_storage knitd_core PRIVATE knitd_preview)

add_library(knitd_worker_remote STATIC remote_source.cpp)
target_link_libraries(knitd_worker_remote PUBLIC knitd_workers knitd_proto)

find_package(CLI11 REQUIRED CONFIG)
add_executable(knitd-worker worker_main.cpp)
target_link_libraries(knitd-worker PRIVATE knitd_worker_remote CLI11::CLI11)
