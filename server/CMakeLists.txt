# knitd: the server binary. gRPC lives in grpc_services.cpp only, Beast in
# http_front.cpp only; app.cpp (auth, limits, submit path, metrics) is shared.
find_package(CLI11 REQUIRED CONFIG)
find_package(nlohmann_json 3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)  # HTTPS through Boost.Asio's ssl::stream

add_library(knitd_server STATIC app.cpp grpc_services.cpp http_front.cpp static_files.cpp)
target_link_libraries(knitd_server
  PUBLIC knitd_workers knitd_proto
  PRIVATE nlohmann_json::nlohmann_json Boost::headers gRPC::grpc++_reflection OpenSSL::SSL OpenSSL::Crypto)

add_executable(knitd main.cpp)
target_link_libraries(knitd PRIVATE knitd_server CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)
