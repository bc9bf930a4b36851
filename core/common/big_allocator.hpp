// BigAllocator: an allocator for the few very large arrays of the pipeline
// (program lines, loops, needle visits). Allocations of 256 KiB and more are
// mapped directly and marked for transparent huge pages, so filling them
// costs one page fault per 2 MiB instead of one per 4 KiB; on virtual
// machines, where a fault is expensive, that is most of the cost of
// simulating a large program. Smaller allocations use operator new.
#pragma once

#include <cstddef>
#include <new>
#include <vector>

namespace knitd {

namespace detail {
void* big_allocate(std::size_t bytes);
void big_deallocate(void* p, std::size_t bytes) noexcept;
}  // namespace detail

template <class T>
struct BigAllocator {
  using value_type = T;
  BigAllocator() noexcept = default;
  template <class U>
  BigAllocator(const BigAllocator<U>&) noexcept {}  // NOLINT(google-explicit-constructor)

  T* allocate(std::size_t n) {
    if (n > static_cast<std::size_t>(-1) / sizeof(T)) throw std::bad_array_new_length();
    return static_cast<T*>(detail::big_allocate(n * sizeof(T)));
  }
  void deallocate(T* p, std::size_t n) noexcept { detail::big_deallocate(p, n * sizeof(T)); }

  template <class U>
  friend bool operator==(const BigAllocator&, const BigAllocator<U>&) noexcept {
    return true;
  }
};

// A vector for arrays that may hold millions of elements.
template <class T>
using BigVector = std::vector<T, BigAllocator<T>>;

}  // namespace knitd
