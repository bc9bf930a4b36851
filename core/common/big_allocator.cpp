#include "core/common/big_allocator.hpp"

#include <sys/mman.h>

#include <cstdint>

namespace knitd::detail {

namespace {
constexpr std::size_t kHuge = std::size_t{2} << 20;  // 2 MiB
// From this size on a block gets its own huge-page mapping: zeroing one 2 MiB
// page costs less than faulting in 64 small pages on a VM.
constexpr std::size_t kThreshold = std::size_t{256} << 10;
std::size_t mapped_size(std::size_t bytes) { return (bytes + kHuge - 1) / kHuge * kHuge + kHuge; }
}  // namespace

// Large blocks are mapped with one spare huge page so the block can start on
// a 2 MiB boundary; the offset to the mapping's start sits just before it.
void* big_allocate(std::size_t bytes) {
  if (bytes < kThreshold) return ::operator new(bytes);
  const std::size_t size = mapped_size(bytes);
  void* base = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (base == MAP_FAILED) throw std::bad_alloc();
  // mmap returns 4 KiB-aligned memory; the first 2 MiB boundary past the
  // offset word leaves at least roundup(bytes) before the mapping's end.
  auto start = reinterpret_cast<std::uintptr_t>(base);
  std::uintptr_t aligned = (start + sizeof(std::uintptr_t) + kHuge - 1) & ~(std::uintptr_t{kHuge} - 1);
  reinterpret_cast<std::uintptr_t*>(aligned)[-1] = aligned - start;
#ifdef MADV_HUGEPAGE
  ::madvise(reinterpret_cast<void*>(aligned), size - (aligned - start), MADV_HUGEPAGE);
#endif
  return reinterpret_cast<void*>(aligned);
}

void big_deallocate(void* p, std::size_t bytes) noexcept {
  if (!p) return;
  if (bytes < kThreshold) {
    ::operator delete(p);
    return;
  }
  auto aligned = reinterpret_cast<std::uintptr_t>(p);
  std::uintptr_t offset = reinterpret_cast<std::uintptr_t*>(aligned)[-1];
  ::munmap(reinterpret_cast<void*>(aligned - offset), mapped_size(bytes));
}

}  // namespace knitd::detail
