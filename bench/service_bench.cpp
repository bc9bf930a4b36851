// service_bench: load on a running knitd over gRPC. Many clients submit a
// small mesh as fast as they can, then GetJob is paced at a fixed rate;
// prints JSON lines (submits per second, p50/p99 latencies, server memory).
//   service_bench --server ADDR --key KEY [--http ADDR] [--clients N] [--seconds S]
//                 [--get-rps R] [--phase submit|get|both]
// Server memory is read from the HTTP front's /metrics when --http is given.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <mutex>
#include <thread>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "knitd/v1/knitd.grpc.pb.h"

namespace pb = knitd::v1;
using Clock = std::chrono::steady_clock;

namespace {

const char* kMesh =
    "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\n"
    "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n";

double pct(std::vector<double>& v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))];
}

// knitd_resident_memory_bytes from GET /metrics (plain socket, HTTP/1.0).
double server_rss_mb(const std::string& http) {
  if (http.empty()) return -1;
  auto colon = http.rfind(':');
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(std::stoi(http.substr(colon + 1))));
  inet_pton(AF_INET, http.substr(0, colon) == "localhost" ? "127.0.0.1" : http.substr(0, colon).c_str(), &a.sin_addr);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return close(fd), -1;
  std::string req = "GET /metrics HTTP/1.0\r\n\r\n";
  if (write(fd, req.data(), req.size()) < 0) return close(fd), -1;
  std::string resp;
  char buf[4096];
  for (ssize_t n; (n = read(fd, buf, sizeof buf)) > 0;) resp.append(buf, static_cast<std::size_t>(n));
  close(fd);
  auto p = resp.find("\nknitd_resident_memory_bytes ");
  if (p == std::string::npos) return -1;
  return std::stod(resp.substr(p + 29)) / (1 << 20);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"service_bench: submits and GetJob against a running knitd"};
  std::string server = "127.0.0.1:7443", key, http, phase = "both";
  int clients = 16;
  double seconds = 5, get_rps = 200;
  app.add_option("--server", server, "knitd gRPC address");
  app.add_option("--key", key, "a storefront key")->required();
  app.add_option("--http", http, "knitd HTTP address, for the server's memory from /metrics");
  app.add_option("--clients", clients, "concurrent submitting clients (default 16)");
  app.add_option("--seconds", seconds, "length of each phase (default 5)");
  app.add_option("--get-rps", get_rps, "GetJob requests per second in the get phase (default 200)");
  app.add_option("--phase", phase, "submit, get or both")->check(CLI::IsMember({"submit", "get", "both"}));
  CLI11_PARSE(app, argc, argv);

  auto channel = grpc::CreateChannel(server, grpc::InsecureChannelCredentials());
  auto stub = pb::JobService::NewStub(channel);
  auto prepare = [&](grpc::ClientContext& ctx) {
    ctx.AddMetadata("authorization", "Bearer " + key);
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  };
  std::vector<std::int64_t> ids;
  std::mutex mu;

  if (phase != "get") {
    std::atomic<bool> go{true};
    std::atomic<long> accepted{0}, refused{0};
    std::vector<double> lat;
    std::vector<std::thread> ts;
    const auto t0 = Clock::now();
    for (int c = 0; c < clients; ++c)
      ts.emplace_back([&] {
        std::vector<double> mine;
        std::vector<std::int64_t> my_ids;
        while (go.load()) {
          auto s0 = Clock::now();
          grpc::ClientContext ctx;
          prepare(ctx);
          pb::SubmitJobResponse resp;
          auto w = stub->SubmitJob(&ctx, &resp);
          pb::SubmitJobRequest h;
          h.mutable_header()->set_file_name("tet.obj");
          h.mutable_header()->set_params_json("{\"size_mm\": 40}");
          w->Write(h);
          pb::SubmitJobRequest c;
          c.set_chunk(kMesh);
          w->Write(c);
          w->WritesDone();
          auto st = w->Finish();
          double ms = std::chrono::duration<double, std::milli>(Clock::now() - s0).count();
          if (st.ok()) {
            ++accepted;
            mine.push_back(ms);
            my_ids.push_back(resp.job().id());
          } else {
            ++refused;
            if (refused.load() < 5) std::fprintf(stderr, "service_bench: submit refused: %s\n", st.error_message().c_str());
          }
        }
        std::lock_guard lk(mu);
        lat.insert(lat.end(), mine.begin(), mine.end());
        ids.insert(ids.end(), my_ids.begin(), my_ids.end());
      });
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    go = false;
    for (auto& t : ts) t.join();
    double el = std::chrono::duration<double>(Clock::now() - t0).count();
    std::printf("{\"bench\":\"submit\",\"clients\":%d,\"seconds\":%.2f,\"accepted\":%ld,\"refused\":%ld,"
                "\"submits_per_s\":%.1f,\"p50_ms\":%.3f,\"p99_ms\":%.3f,\"server_rss_mb\":%.1f}\n",
                clients, el, accepted.load(), refused.load(), double(accepted.load()) / el, pct(lat, 0.5),
                pct(lat, 0.99), server_rss_mb(http));
    std::fflush(stdout);
  }

  if (phase != "submit") {
    if (ids.empty()) {
      grpc::ClientContext ctx;
      prepare(ctx);
      pb::ListJobsRequest r;
      r.set_page_size(1000);
      pb::ListJobsResponse resp;
      if (stub->ListJobs(&ctx, r, &resp).ok())
        for (const auto& j : resp.jobs()) ids.push_back(j.id());
    }
    if (ids.empty()) return std::fprintf(stderr, "service_bench: no jobs to get\n"), 1;
    // Paced: 4 threads share the rate, each sending on its own schedule.
    const int threads = 4;
    std::vector<double> lat;
    std::atomic<long> errors{0};
    std::vector<std::thread> ts;
    const auto t0 = Clock::now();
    const auto end = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
    for (int t = 0; t < threads; ++t)
      ts.emplace_back([&, t] {
        const auto period = std::chrono::duration<double>(threads / get_rps);
        auto next = t0 + std::chrono::duration_cast<Clock::duration>(period * (double(t) / threads));
        std::vector<double> mine;
        std::size_t i = static_cast<std::size_t>(t);
        while (next < end) {
          std::this_thread::sleep_until(next);
          next += std::chrono::duration_cast<Clock::duration>(period);
          auto s0 = Clock::now();
          grpc::ClientContext ctx;
          prepare(ctx);
          pb::GetJobRequest r;
          r.set_id(ids[i++ % ids.size()]);
          pb::Job j;
          auto st = stub->GetJob(&ctx, r, &j);
          if (!st.ok()) ++errors;
          else mine.push_back(std::chrono::duration<double, std::milli>(Clock::now() - s0).count());
        }
        std::lock_guard lk(mu);
        lat.insert(lat.end(), mine.begin(), mine.end());
      });
    for (auto& t : ts) t.join();
    double el = std::chrono::duration<double>(Clock::now() - t0).count();
    std::printf("{\"bench\":\"get_job\",\"target_rps\":%.0f,\"seconds\":%.2f,\"requests\":%zu,\"errors\":%ld,"
                "\"rps\":%.1f,\"p50_ms\":%.3f,\"p99_ms\":%.3f,\"server_rss_mb\":%.1f}\n",
                get_rps, el, lat.size(), errors.load(), double(lat.size()) / el, pct(lat, 0.5), pct(lat, 0.99),
                server_rss_mb(http));
  }
  return 0;
}
