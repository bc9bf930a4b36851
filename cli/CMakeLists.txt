find_package(CLI11 REQUIRED CONFIG)
find_package(nlohmann_json 3 REQUIRED)

add_executable(knitctl knitctl.cpp knitout_commands.cpp mesh_commands.cpp preview_commands.cpp edit_commands.cpp)
target_link_libraries(knitctl PRIVATE knitd_core knitd_png knitd_preview CLI11::CLI11 nlohmann_json::nlohmann_json)
# The commands against a knitd server (gRPC), with the service.
if(KNITD_BUILD_SERVICE)
  target_sources(knitctl PRIVATE remote_commands.cpp)
  target_compile_definitions(knitctl PRIVATE KNITD_WITH_SERVICE=1)
  target_link_libraries(knitctl PRIVATE knitd_proto)
endif()
