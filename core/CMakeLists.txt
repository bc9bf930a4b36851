# knitd_core: the pipeline. Depends on the standard library, Eigen, OpenMesh and
# header-only nlohmann-json; never on gRPC, SQLite or Asio.
find_package(nlohmann_json 3 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMesh REQUIRED CONFIG)

# Built-in machine profiles: data/machines/*.json compiled into the library.
file(GLOB KNITD_PROFILE_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/../data/machines/*.json)
list(SORT KNITD_PROFILE_FILES)
list(JOIN KNITD_PROFILE_FILES "|" KNITD_PROFILE_LIST)
set(KNITD_PROFILES_CPP ${CMAKE_CURRENT_BINARY_DIR}/builtin_profiles.cpp)
add_custom_command(
  OUTPUT ${KNITD_PROFILES_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${KNITD_PROFILES_CPP} "-DFILES=${KNITD_PROFILE_LIST}"
          -DNS=knitd::knitout -DVAR=kBuiltinProfiles
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_json.cmake
  DEPENDS ${KNITD_PROFILE_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/embed_json.cmake
  COMMENT "Embedding machine profiles"
  VERBATIM)

# Built-in face libraries: data/faces/*.json, likewise.
file(GLOB KNITD_FACE_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/../data/faces/*.json)
list(SORT KNITD_FACE_FILES)
list(JOIN KNITD_FACE_FILES "|" KNITD_FACE_LIST)
set(KNITD_FACES_CPP ${CMAKE_CURRENT_BINARY_DIR}/builtin_faces.cpp)
add_custom_command(
  OUTPUT ${KNITD_FACES_CPP}
  COMMAND ${CMAKE_COMMAND} -DOUT=${KNITD_FACES_CPP} "-DFILES=${KNITD_FACE_LIST}"
          -DNS=knitd::stitchmesh -DVAR=kBuiltinFaces
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_json.cmake
  DEPENDS ${KNITD_FACE_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/embed_json.cmake
  COMMENT "Embedding face libraries"
  VERBATIM)

add_library(knitd_core
  common/expected.cpp
  common/big_allocator.cpp
  knitout/program.cpp
  knitout/diagnostics.cpp
  knitout/parser.cpp
  knitout/machine_profile.cpp
  knitout/simulator.cpp
  io/files.cpp
  mesh/mesh.cpp
  field/field.cpp
  field/time_field.cpp
  knitgraph/knitgraph.cpp
  remesh/level_set.cpp
  remesh/link.cpp
  remesh/remesh.cpp
  remesh/trim.cpp
  trace/traced_yarn.cpp
  trace/trace.cpp
  asm/face_library.cpp
  asm/face_program.cpp
  asm/stitch_mesh.cpp
  asm/yarn_geometry.cpp
  asm/edit.cpp
  asm/texture.cpp
  asm/smobj.cpp
  asm/edit_script.cpp
  schedule/transfer_plan.cpp
  schedule/bind_off.cpp
  schedule/layout_change.cpp
  schedule/compile.cpp
  pipeline_run.cpp
  ${KNITD_PROFILES_CPP}
  ${KNITD_FACES_CPP})
target_include_directories(knitd_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(knitd_core PUBLIC OpenMeshCore PRIVATE nlohmann_json::nlohmann_json Eigen3::Eigen)
# OpenMesh's headers warn under -Wpedantic; they are not ours to fix.
get_target_property(_om_inc OpenMeshCore INTERFACE_INCLUDE_DIRECTORIES)
if(_om_inc)
  target_include_directories(knitd_core SYSTEM PUBLIC ${_om_inc})
endif()

# knitd_png: texture images from PNG files (libpng), kept out of knitd_core so
# the pipeline library depends on the standard library only.
find_package(PNG REQUIRED)
add_library(knitd_png STATIC asm/png_image.cpp)
target_link_libraries(knitd_png PUBLIC knitd_core PRIVATE PNG::PNG)
