// Bounded-memory statistics for durations in integer nanoseconds.
//
// LogHistogram is a log-linear ("HDR") histogram: values below 2048 ns are counted exactly
// (1 ns buckets); above, each power of two [2^k, 2^(k+1)) is split into 1024 equal buckets, so a
// bucket is at most 1/1024 of its values wide. Percentiles are reported as the bucket midpoint,
// clamped to the exact observed min/max: the error is at most half a bucket, i.e. <= 1 ns below
// 2048 ns and < value/1024 (0.1 %) above. Each bucket also keeps the sum of its samples, and a
// percentile is reported as the mean of the samples in its bucket (clamped to the exact observed
// min/max): the error is below one bucket width (< 1 ns below 2048 ns, < value/1024 above; at
// 1 ms < 512 ns) and zero whenever the bucket holds a single distinct value, which is always
// the case for microsecond candump timestamps below 1.048 ms (buckets narrower than 1 us).
// Storage is allocated per power of two on first use (16 KiB each, at most 54), so a typical
// period or latency distribution costs 16-64 KiB regardless of the number of samples.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <vector>

namespace imptrack::timing {

class LogHistogram {
 public:
  static constexpr int kSubBits = 10;                // 1024 sub-buckets per power of two
  static constexpr std::int64_t kExactBelow = 2048;  // 2^(kSubBits+1)

  void add(std::int64_t v, std::uint64_t n = 1);  // negative values are counted as 0
  [[nodiscard]] std::uint64_t count() const { return count_; }
  [[nodiscard]] std::int64_t min() const { return min_; }
  [[nodiscard]] std::int64_t max() const { return max_; }
  // Nearest-rank percentile, q in [0, 1]: the value of the ceil(q*N)-th smallest sample,
  // within the resolution stated above. 0 when empty.
  [[nodiscard]] double quantile(double q) const;
  // Visits non-empty buckets in increasing order: lower bound (inclusive), width, count, and the
  // mean of the samples in the bucket.
  void for_each(const std::function<void(std::int64_t lo, std::int64_t width, std::uint64_t n,
                                         double mean)>& f) const;
  // Samples strictly above `threshold` (the bucket mean decides for the straddling bucket).
  [[nodiscard]] std::uint64_t count_above(double threshold) const;

  static void bucket_of(std::int64_t v, int& block, int& index);
  static void bucket_range(int block, int index, std::int64_t& lo, std::int64_t& width);

 private:
  struct Bucket {
    std::uint64_t n = 0;
    std::uint64_t offset_sum = 0;  // sum of (sample - bucket lower bound)
  };
  std::vector<std::unique_ptr<Bucket[]>> blocks_;
  std::uint64_t count_ = 0;
  std::int64_t min_ = std::numeric_limits<std::int64_t>::max();
  std::int64_t max_ = std::numeric_limits<std::int64_t>::min();
};

// Welford running mean / variance with exact min and max.
class RunningStats {
 public:
  void add(double x) {
    ++n_;
    double d = x - mean_;
    mean_ += d / static_cast<double>(n_);
    m2_ += d * (x - mean_);
    if (x < min_) min_ = x;
    if (x > max_) max_ = x;
  }
  [[nodiscard]] std::uint64_t count() const { return n_; }
  [[nodiscard]] double mean() const { return n_ ? mean_ : 0.0; }
  // Population standard deviation (divides by N), as for a complete record.
  [[nodiscard]] double stddev() const {
    return n_ > 1 ? std::sqrt(m2_ / static_cast<double>(n_)) : 0.0;
  }
  [[nodiscard]] double min() const { return n_ ? min_ : 0.0; }
  [[nodiscard]] double max() const { return n_ ? max_ : 0.0; }

 private:
  std::uint64_t n_ = 0;
  double mean_ = 0.0, m2_ = 0.0;
  double min_ = std::numeric_limits<double>::infinity();
  double max_ = -std::numeric_limits<double>::infinity();
};

}  // namespace imptrack::timing
