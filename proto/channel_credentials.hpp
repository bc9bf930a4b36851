// Client channel credentials for knitd's gRPC API, shared by knitctl's remote
// commands and knitd-worker: TLS trusting the PEM roots in `tls_ca`, or
// plaintext when it is empty. Include only where grpcpp is already used.
#pragma once

#include <fstream>
#include <memory>
#include <sstream>
#include <string>

#include <grpcpp/grpcpp.h>

namespace knitd::proto {

inline std::shared_ptr<grpc::ChannelCredentials> channel_credentials(const std::string& tls_ca) {
  if (tls_ca.empty()) return grpc::InsecureChannelCredentials();
  std::ifstream in(tls_ca, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  grpc::SslCredentialsOptions opts;
  opts.pem_root_certs = ss.str();
  return grpc::SslCredentials(opts);
}

}  // namespace knitd::proto
