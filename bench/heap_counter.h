// Heap accounting for the benchmarks: replaces malloc, calloc, realloc, free and the aligned
// allocators of this program (glibc: the originals are __libc_*), so every heap byte is counted,
// whoever asks for it — our code, Eigen (which calls malloc itself), the standard library, Ceres,
// SuiteSparse. Sizes are the allocator's usable sizes (malloc_usable_size), so a block counts
// what it really occupies, a few bytes above the request.
//
//   HeapScope scope;            // starts a measurement at the current live heap
//   ... work ...
//   scope.peak_bytes()          // the most bytes live above the start at any moment
//   scope.allocations()         // allocations made since the start
//
// Deterministic (the same program and input give the same counts, whatever the machine load),
// which is why memory is measured this way rather than by resident set size. Counts are
// process-wide: measure on one thread. Include this header in exactly one translation unit of a
// program (it defines the allocator functions); glibc only.
#pragma once

#include <malloc.h>

#include <atomic>
#include <cstddef>
#include <cstdint>

extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* pointer, std::size_t size);
void __libc_free(void* pointer);
void* __libc_memalign(std::size_t alignment, std::size_t size);
}

namespace tensegrity::bench {

struct HeapCounters {
  std::atomic<std::int64_t> live{0};
  std::atomic<std::int64_t> peak{0};
  std::atomic<std::int64_t> allocations{0};
};

inline HeapCounters& Counters() {
  static HeapCounters counters;  // constant-initialised: safe before main
  return counters;
}

inline void NoteAllocated(void* pointer) {
  if (pointer == nullptr) return;
  HeapCounters& c = Counters();
  const std::int64_t live =
      c.live.fetch_add(static_cast<std::int64_t>(malloc_usable_size(pointer)),
                       std::memory_order_relaxed) +
      static_cast<std::int64_t>(malloc_usable_size(pointer));
  c.allocations.fetch_add(1, std::memory_order_relaxed);
  std::int64_t peak = c.peak.load(std::memory_order_relaxed);
  while (live > peak && !c.peak.compare_exchange_weak(peak, live, std::memory_order_relaxed)) {
  }
}

inline void NoteFreed(void* pointer) {
  if (pointer == nullptr) return;
  Counters().live.fetch_sub(static_cast<std::int64_t>(malloc_usable_size(pointer)),
                            std::memory_order_relaxed);
}

// A measurement from its construction on.
class HeapScope {
 public:
  HeapScope()
      : start_live_(Counters().live.load()), start_allocations_(Counters().allocations.load()) {
    Counters().peak.store(start_live_);
  }
  std::int64_t peak_bytes() const { return Counters().peak.load() - start_live_; }
  std::int64_t live_bytes() const { return Counters().live.load() - start_live_; }
  std::int64_t allocations() const { return Counters().allocations.load() - start_allocations_; }

 private:
  std::int64_t start_live_;
  std::int64_t start_allocations_;
};

}  // namespace tensegrity::bench

extern "C" {
void* malloc(std::size_t size) {
  void* p = __libc_malloc(size);
  tensegrity::bench::NoteAllocated(p);
  return p;
}
void* calloc(std::size_t count, std::size_t size) {
  void* p = __libc_calloc(count, size);
  tensegrity::bench::NoteAllocated(p);
  return p;
}
void* realloc(void* pointer, std::size_t size) {
  tensegrity::bench::NoteFreed(pointer);
  void* p = __libc_realloc(pointer, size);
  if (p == nullptr && size != 0) {
    tensegrity::bench::NoteAllocated(pointer);  // failed: the old block is still there
    return p;
  }
  tensegrity::bench::NoteAllocated(p);
  return p;
}
void free(void* pointer) {
  tensegrity::bench::NoteFreed(pointer);
  __libc_free(pointer);
}
void* memalign(std::size_t alignment, std::size_t size) {
  void* p = __libc_memalign(alignment, size);
  tensegrity::bench::NoteAllocated(p);
  return p;
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
  return memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  void* p = __libc_memalign(alignment, size);
  if (p == nullptr) return 12;  // ENOMEM
  tensegrity::bench::NoteAllocated(p);
  *out = p;
  return 0;
}
}
