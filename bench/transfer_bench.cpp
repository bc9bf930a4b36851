// Transfer planner: passes, transfers and planning time on the reference cases.
//
//   build/bin/transfer_bench [--repeat R]
//
// Prints one JSON object per case:
//   {"bench":"transfer","case":...,"loops":...,"max_racking":...,"slack":...,
//    "passes":...,"transfers":...,"racks":...,
//    "autoknit_passes":...,"autoknit_transfers":...,"us":...,"ok":true}
// autoknit_* are the results of autoknit's planner on the same case (as
// given with the task); "us" is the best of R runs (default 5) in
// microseconds. A case the planner rejects prints "ok":false and the error.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "core/schedule/transfer_plan.hpp"

namespace {

using knitd::schedule::Bed;
using knitd::schedule::Needle;
using Layout = std::vector<Needle>;

// A tube of w front and w back loops in cycle order: f0..f(w-1), then b(w-1)..b0 (plus base).
Layout tube(int w, int base) {
  Layout l;
  for (int i = 0; i < w; ++i) l.push_back({Bed::Front, base + i});
  for (int i = w - 1; i >= 0; --i) l.push_back({Bed::Back, base + i});
  return l;
}
Layout sheet(int w, int base) {
  Layout l;
  for (int i = 0; i < w; ++i) l.push_back({Bed::Front, base + i});
  return l;
}
Layout shifted(Layout l, int s) {
  for (auto& n : l) n.index += s;
  return l;
}
// Every loop takes the needle of the loop `by` places further round the cycle.
Layout rolled(const Layout& l, int by) {
  Layout out(l.size());
  const int n = static_cast<int>(l.size());
  for (int i = 0; i < n; ++i) out[i] = l[((i + by) % n + n) % n];
  return out;
}
// A 2 x w tube whose four edge loops are stacked onto their neighbours.
Layout narrowed(const Layout& l, int w) {
  Layout out = l;
  out[0] = l[1];
  out[w - 1] = l[w - 2];
  out[w] = l[w + 1];
  out[2 * w - 1] = l[2 * w - 2];
  return out;
}

struct Case {
  const char* name;
  bool cycle;
  Layout from, to;
  int max_racking;
  int ref_passes, ref_transfers;
};

}  // namespace

int main(int argc, char** argv) {
  int repeat = 5;
  for (int a = 1; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = std::max(1, std::atoi(argv[++a]));
    else {
      std::fprintf(stderr, "usage: transfer_bench [--repeat R]\n");
      return 2;
    }
  }
  const int base = 10;
  const Layout t10 = tube(10, base);
  std::vector<Case> cases = {
      {"sheet20_shift+7", false, sheet(20, base), shifted(sheet(20, base), 7), 4, 2, 40},
      {"tube2x10_shift+3", true, t10, shifted(t10, 3), 4, 3, 40},
      {"tube2x10_shift+7", true, t10, shifted(t10, 7), 4, 5, 80},
      {"tube2x10_shift+3_rack1", true, t10, shifted(t10, 3), 1, 7, 120},
      {"tube2x10_narrow_to_2x8", true, t10, narrowed(t10, 10), 4, 7, 38},
      {"tube2x10_roll1", true, t10, rolled(t10, 1), 4, 6, 82},
  };
  for (const Case& c : cases) {
    knitd::schedule::PlanLimits lim;
    lim.max_racking = c.max_racking;
    double best_us = 1e300;
    knitd::Expected<knitd::schedule::TransferPlan> result = knitd::schedule::TransferPlan{};
    for (int r = 0; r < repeat; ++r) {
      auto t0 = std::chrono::steady_clock::now();
      result = c.cycle ? knitd::schedule::plan_cycle_transfers(c.from, c.to, lim)
                       : knitd::schedule::plan_sheet_transfers(c.from, c.to, lim);
      auto t1 = std::chrono::steady_clock::now();
      best_us = std::min(best_us, std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
    if (result) {
      std::printf(
          "{\"bench\":\"transfer\",\"case\":\"%s\",\"loops\":%zu,\"max_racking\":%d,\"slack\":%d,"
          "\"passes\":%d,\"transfers\":%d,\"racks\":%d,\"autoknit_passes\":%d,\"autoknit_transfers\":%d,"
          "\"us\":%.1f,\"ok\":true}\n",
          c.name, c.from.size(), lim.max_racking, lim.slack, result->passes, result->transfers, result->racks,
          c.ref_passes, c.ref_transfers, best_us);
    } else {
      std::string msg = result.error().to_string();
      for (auto& ch : msg)
        if (ch == '"' || ch == '\\') ch = '\'';
      std::printf(
          "{\"bench\":\"transfer\",\"case\":\"%s\",\"loops\":%zu,\"max_racking\":%d,\"slack\":%d,"
          "\"autoknit_passes\":%d,\"autoknit_transfers\":%d,\"us\":%.1f,\"ok\":false,\"error\":\"%s\"}\n",
          c.name, c.from.size(), lim.max_racking, lim.slack, c.ref_passes, c.ref_transfers, best_us, msg.c_str());
    }
    std::fflush(stdout);
  }
  return 0;
}
