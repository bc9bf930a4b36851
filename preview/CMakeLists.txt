# knitd_preview: pictures of a job (stitch pattern views as SVG and PNG, the
# needle-bed timeline as SVG and optionally PNG, yarn geometry as binary
# glTF). Drawn on the CPU by Cairo (its SVG and image surfaces); glTF written
# by Debian's tinygltf. Their headers stay in
# preview/*.cpp; the public header is preview/preview.hpp.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
find_package(TinyGLTF REQUIRED CONFIG)

add_library(knitd_preview STATIC canvas.cpp pattern.cpp timeline.cpp glb.cpp)
target_link_libraries(knitd_preview PUBLIC knitd_core PRIVATE PkgConfig::CAIRO TinyGLTF::TinyGLTF)
