// libFuzzer target: the mesh readers and checks on arbitrary bytes. The first
// byte picks the format; the rest is the file. Loading must either fail with
// an error or give a mesh that refines within its face limit.
#include <cstdint>
#include <cstdlib>
#include <span>

#include "core/mesh/mesh.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  using knitd::mesh::MeshFormat;
  const MeshFormat formats[] = {MeshFormat::Obj, MeshFormat::Off, MeshFormat::Ply, MeshFormat::Stl};
  MeshFormat f = formats[data[0] % 4];
  knitd::mesh::MeshOptions opt;
  opt.max_faces = 20000;
  if (data[0] & 0x10) opt.size_mm = 50;
  auto m = knitd::mesh::load_mesh({reinterpret_cast<const std::byte*>(data + 1), size - 1}, f, opt, "fuzz");
  if (!m) {
    if (m.error().message.empty()) std::abort();
    return 0;
  }
  if (m->tri.n_faces() == 0) std::abort();  // load_mesh promised a non-empty mesh
  (void)knitd::mesh::refine(*m, 5.0, 20000);
  return 0;
}
