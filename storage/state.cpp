// Names and the job state machine's table.
#include <array>

#include "storage/storage.hpp"

namespace knitd::storage {

namespace {
constexpr std::array<const char*, 10> kJobStates = {
    "received", "designing", "designed", "compiling", "ready",
    "claimed",  "fabricating", "done",   "failed",    "cancelled"};
constexpr std::array<const char*, 4> kRoles = {"storefront", "shop", "worker", "admin"};
constexpr std::array<const char*, 3> kTaskKinds = {"design", "compile", "preview"};
constexpr std::array<const char*, 5> kTaskStates = {"queued", "leased", "done", "failed", "cancelled"};
constexpr std::array<const char*, 4> kClaimStates = {"active", "released", "expired", "finished"};

template <class E, std::size_t N>
std::optional<E> parse(std::string_view s, const std::array<const char*, N>& names) {
  for (std::size_t i = 0; i < N; ++i)
    if (s == names[i]) return static_cast<E>(i);
  return std::nullopt;
}
}  // namespace

const char* to_string(JobState s) { return kJobStates.at(static_cast<std::size_t>(s)); }
const char* to_string(Role r) { return kRoles.at(static_cast<std::size_t>(r)); }
const char* to_string(TaskKind k) { return kTaskKinds.at(static_cast<std::size_t>(k)); }
const char* to_string(TaskState s) { return kTaskStates.at(static_cast<std::size_t>(s)); }
const char* to_string(ClaimState s) { return kClaimStates.at(static_cast<std::size_t>(s)); }

std::optional<JobState> parse_job_state(std::string_view s) { return parse<JobState>(s, kJobStates); }
std::optional<Role> parse_role(std::string_view s) { return parse<Role>(s, kRoles); }
std::optional<TaskKind> parse_task_kind(std::string_view s) { return parse<TaskKind>(s, kTaskKinds); }
std::optional<TaskState> parse_task_state(std::string_view s) { return parse<TaskState>(s, kTaskStates); }
std::optional<ClaimState> parse_claim_state(std::string_view s) { return parse<ClaimState>(s, kClaimStates); }

bool is_terminal(JobState s) {
  return s == JobState::Done || s == JobState::Failed || s == JobState::Cancelled;
}

bool transition_allowed(JobState from, JobState to) {
  using S = JobState;
  if (is_terminal(from)) return false;
  if (to == S::Failed || to == S::Cancelled) return true;
  switch (from) {
    case S::Received: return to == S::Designing;
    case S::Designing: return to == S::Designed;
    case S::Designed: return to == S::Compiling;
    case S::Compiling: return to == S::Ready || to == S::Designed;
    case S::Ready: return to == S::Claimed || to == S::Compiling;
    case S::Claimed: return to == S::Fabricating || to == S::Ready;
    case S::Fabricating: return to == S::Done || to == S::Ready;
    default: return false;
  }
}

}  // namespace knitd::storage
