#pragma once
// A ring of at most `capacity` values, allocated once: pushing onto a full ring drops the
// oldest. For the histories kept on the per-step path (no allocation after construction).
#include <cstddef>
#include <vector>

namespace tsmpc::loop {

template <class T>
class Ring {
 public:
  // Per-step path: no.
  explicit Ring(std::size_t capacity) : slots_(capacity) {}
  // Each slot made ready by prepare(T&) (for instance given the capacity pushing will need).
  template <class Prepare>
  Ring(std::size_t capacity, Prepare prepare) : slots_(capacity) {
    for (T& s : slots_) prepare(s);
  }

  // Per-step path: yes (this and the rest; none allocates).
  void push_back(const T& v) {
    if (slots_.empty()) return;
    slots_[(first_ + size_) % slots_.size()] = v;
    if (size_ < slots_.size())
      ++size_;
    else
      first_ = (first_ + 1) % slots_.size();
  }
  void clear() {
    first_ = 0;
    size_ = 0;
  }
  // i = 0 is the oldest.
  const T& operator[](std::size_t i) const { return slots_[(first_ + i) % slots_.size()]; }
  const T& front() const { return (*this)[0]; }
  const T& back() const { return (*this)[size_ - 1]; }
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }

 private:
  std::vector<T> slots_;
  std::size_t first_ = 0, size_ = 0;
};

}  // namespace tsmpc::loop
