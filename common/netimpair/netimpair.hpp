#pragma once
// Network impairment in userspace: which packets a queue reader drops, when it releases the others
// (delay with jitter; reordering follows when the jitter spans more than the gap between packets),
// and the statistics both the impairer and the probe report. Times are nanoseconds of one
// monotonic clock. The random stream is the project's own (splitmix64 and Box-Muller), so a seed
// gives the same draws with any standard library.
#include <cstdint>
#include <optional>
#include <queue>
#include <string>
#include <vector>

namespace tsmpc::netimpair {

enum class Jitter { uniform, normal };

struct ImpairConfig {
  double delay_ms = 0.0;            // mean hold of a packet
  double jitter = 0.0;              // relative spread: uniform half-width or normal sigma, as a fraction of delay_ms
  Jitter dist = Jitter::uniform;    // shape of the spread
  double loss_pct = 0.0;            // percentage of packets dropped, in [0, 100)
  bool fifo = false;                // never release a packet before one that arrived earlier
  uint64_t seed = 1;                // seed of the drop and delay draws
};

// Why `c` cannot be applied, naming the field (as the CLI option spells it); nullopt if it can.
std::optional<std::string> invalid(const ImpairConfig& c);

// Uniform doubles in [0, 1) and standard normals from one seed.
class Random {
 public:
  explicit Random(uint64_t seed) : s_(seed) {}
  uint64_t next();
  double uniform() { return static_cast<double>(next() >> 11) * 0x1p-53; }
  double normal();  // Box-Muller; the second value of a pair is kept for the next call

 private:
  uint64_t s_;
  std::optional<double> spare_;
};

// The fate of each packet, in arrival order.
class Scheduler {
 public:
  explicit Scheduler(const ImpairConfig& c);  // throws std::invalid_argument for an invalid config
  // A packet arriving at `now_ns`: nullopt if it is dropped, else the time it is due.
  std::optional<int64_t> admit(int64_t now_ns);
  uint64_t clipped() const { return clipped_; }  // normal draws below a zero hold (held 0)

 private:
  ImpairConfig c_;
  Random rng_;
  int64_t last_due_ = INT64_MIN;
  uint64_t clipped_ = 0;
};

// Held packets, released by due time (arrival order among equal times).
class HoldQueue {
 public:
  void push(uint32_t id, int64_t arrived_ns, int64_t due_ns);
  std::optional<int64_t> next_due() const;
  struct Released {
    uint32_t id;         // the queue's packet id
    int64_t arrived_ns;  // when it was admitted
    uint64_t seq;        // its arrival index
  };
  // Every packet due at `now_ns`, earliest due first.
  std::vector<Released> pop_due(int64_t now_ns);
  std::vector<Released> pop_all();
  std::size_t size() const { return heap_.size(); }

 private:
  struct Entry {
    int64_t due;
    uint64_t seq;
    uint32_t id;
    int64_t arrived;
    bool operator>(const Entry& o) const { return due != o.due ? due > o.due : seq > o.seq; }
  };
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> heap_;
  uint64_t seq_ = 0;
};

// Linear-interpolation quantile (Hyndman-Fan type 7) of sorted values; q in [0, 1].
double quantile_sorted(const std::vector<double>& sorted, double q);

// Summary of a sample of delays.
struct Summary {
  std::size_t n = 0;  // values
  double mean = 0, min = 0, p50 = 0, p99 = 0, max = 0;
};
Summary summarize(std::vector<double> v);

// Counts of delays in fixed bins from 0 (the impairer's achieved holds, over runs of any length).
class Histogram {
 public:
  Histogram(double bin, std::size_t bins) : bin_(bin), counts_(bins, 0) {}
  void add(double x);
  uint64_t count() const { return n_; }
  uint64_t overflow() const { return over_; }  // values at or beyond bins * bin
  double mean() const { return n_ ? sum_ / static_cast<double>(n_) : 0.0; }
  double min() const { return min_; }
  double max() const { return max_; }
  // The q-quantile to within one bin: the middle of the bin holding the ceil(q n)-th value.
  double quantile(double q) const;

 private:
  double bin_;
  std::vector<uint64_t> counts_;
  uint64_t n_ = 0, over_ = 0;
  double sum_ = 0, min_ = 0, max_ = 0;
};

// The Wilson score interval of a proportion k / n for the normal quantile z (two-sided level
// 2 (1 - Phi(z))), and at 95 % (z = 1.959964).
struct Interval {
  double lo, hi;
};
Interval wilson(uint64_t k, uint64_t n, double z);
Interval wilson95(uint64_t k, uint64_t n);

}  // namespace tsmpc::netimpair
