#pragma once
// Heap allocations counted while a test asks for it: malloc, calloc and realloc (wrapped with GNU
// ld --wrap, which Eigen and the C libraries call) and operator new. A test executable links the
// tsmpc_test_alloc library (tests/CMakeLists.txt), which defines the wrappers once and adds the
// link options.
namespace tsmpc::test {

// Counts the allocations of this thread's and every other thread's calls from construction to
// stop() (or destruction). One at a time.
class AllocationCount {
 public:
  AllocationCount();
  ~AllocationCount();
  AllocationCount(const AllocationCount&) = delete;
  AllocationCount& operator=(const AllocationCount&) = delete;
  // Stops counting; returns the allocations seen.
  long stop();

 private:
  bool running_ = true;
};

}  // namespace tsmpc::test
