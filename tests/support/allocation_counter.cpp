// The allocation counters of allocation_counter.hpp: the --wrap'ed malloc family and a replaced
// operator new, both counting while an AllocationCount runs.
#include "allocation_counter.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
void note_allocation() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

extern "C" {
void* __real_malloc(std::size_t size);
void* __real_calloc(std::size_t count, std::size_t size);
void* __real_realloc(void* ptr, std::size_t size);
void* __wrap_malloc(std::size_t size) {
  note_allocation();
  return __real_malloc(size);
}
void* __wrap_calloc(std::size_t count, std::size_t size) {
  note_allocation();
  return __real_calloc(count, size);
}
void* __wrap_realloc(void* ptr, std::size_t size) {
  note_allocation();
  return __real_realloc(ptr, size);
}
}

void* operator new(std::size_t size) {
  note_allocation();
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return ::operator new(size); }
// The default operator delete frees with std::free, which matches the malloc above.

namespace tsmpc::test {

AllocationCount::AllocationCount() {
  g_allocations = 0;
  g_counting = true;
}

AllocationCount::~AllocationCount() {
  if (running_) stop();
}

long AllocationCount::stop() {
  g_counting = false;
  running_ = false;
  return g_allocations.load();
}

}  // namespace tsmpc::test
