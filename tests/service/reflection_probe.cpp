// reflection_probe ADDR: asks the server's reflection service to list its
// services (grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo,
// a raw list_services request through the generic stub, so nothing of
// knitd's proto is used) and prints the names it finds in the answer.
// Exit 0 when knitd.v1.JobService and grpc.health.v1.Health are among them.
#include <cstdio>
#include <string>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

int main(int argc, char** argv) {
  if (argc != 2) return std::fprintf(stderr, "usage: reflection_probe HOST:PORT\n"), 2;
  auto ch = grpc::CreateChannel(argv[1], grpc::InsecureChannelCredentials());
  grpc::GenericStub stub(ch);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  grpc::CompletionQueue cq;
  auto call = stub.PrepareCall(&ctx, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &cq);
  void* tag;
  bool ok;
  auto step = [&](int t) {
    return cq.Next(&tag, &ok) && ok && tag == reinterpret_cast<void*>(static_cast<std::intptr_t>(t));
  };
  call->StartCall(reinterpret_cast<void*>(1));
  if (!step(1)) return std::fprintf(stderr, "reflection_probe: cannot start the call\n"), 1;
  const char req_bytes[] = {0x3a, 0x00};  // field 7 (list_services) = ""
  grpc::Slice s(req_bytes, sizeof req_bytes);
  grpc::ByteBuffer req(&s, 1);
  call->Write(req, reinterpret_cast<void*>(2));
  if (!step(2)) return std::fprintf(stderr, "reflection_probe: write failed\n"), 1;
  call->WritesDone(reinterpret_cast<void*>(3));
  if (!step(3)) return std::fprintf(stderr, "reflection_probe: writes-done failed\n"), 1;
  grpc::ByteBuffer resp;
  call->Read(&resp, reinterpret_cast<void*>(4));
  if (!step(4)) return std::fprintf(stderr, "reflection_probe: no answer\n"), 1;
  grpc::Status st;
  call->Finish(&st, reinterpret_cast<void*>(5));
  cq.Next(&tag, &ok);
  std::vector<grpc::Slice> slices;
  std::string bytes;
  if (resp.Dump(&slices).ok())
    for (const auto& sl : slices) bytes.append(reinterpret_cast<const char*>(sl.begin()), sl.size());
  // Print the printable runs that look like service names.
  std::string cur;
  for (char c : bytes + '\0') {
    if (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_') cur += c;
    else {
      if (cur.find('.') != std::string::npos && cur.size() > 4) std::printf("%s\n", cur.c_str());
      cur.clear();
    }
  }
  bool found = bytes.find("knitd.v1.JobService") != std::string::npos &&
               bytes.find("grpc.health.v1.Health") != std::string::npos;
  return found ? 0 : 1;
}
