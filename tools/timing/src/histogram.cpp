#include "imptrack/timing/histogram.hpp"

#include <algorithm>
#include <bit>

namespace imptrack::timing {
namespace {
constexpr int kBlock0Size = 1 << (LogHistogram::kSubBits + 1);  // 2048 exact buckets
constexpr int kBlockSize = 1 << LogHistogram::kSubBits;         // 1024 per power of two
int block_size(int b) { return b == 0 ? kBlock0Size : kBlockSize; }
}  // namespace

void LogHistogram::bucket_of(std::int64_t v, int& block, int& index) {
  if (v < kExactBelow) {
    block = 0;
    index = static_cast<int>(v < 0 ? 0 : v);
    return;
  }
  const auto u = static_cast<std::uint64_t>(v);
  const int msb = 63 - std::countl_zero(u);  // >= 11
  const int shift = msb - kSubBits;
  block = msb - kSubBits;  // 1 for [2048, 4096)
  index = static_cast<int>((u >> shift) - kBlockSize);
}

void LogHistogram::bucket_range(int block, int index, std::int64_t& lo, std::int64_t& width) {
  if (block == 0) {
    lo = index;
    width = 1;
    return;
  }
  const int shift = block;
  lo = static_cast<std::int64_t>((static_cast<std::uint64_t>(index) + kBlockSize) << shift);
  width = std::int64_t{1} << shift;
}

void LogHistogram::add(std::int64_t v, std::uint64_t n) {
  if (v < 0) v = 0;
  int b = 0, i = 0;
  bucket_of(v, b, i);
  if (static_cast<std::size_t>(b) >= blocks_.size())
    blocks_.resize(static_cast<std::size_t>(b) + 1);
  auto& blk = blocks_[static_cast<std::size_t>(b)];
  if (!blk) {
    const int sz = block_size(b);
    blk = std::make_unique<Bucket[]>(static_cast<std::size_t>(sz));
  }
  std::int64_t lo = 0, w = 0;
  bucket_range(b, i, lo, w);
  blk[static_cast<std::size_t>(i)].n += n;
  blk[static_cast<std::size_t>(i)].offset_sum += static_cast<std::uint64_t>(v - lo) * n;
  count_ += n;
  min_ = std::min(min_, v);
  max_ = std::max(max_, v);
}

void LogHistogram::for_each(
    const std::function<void(std::int64_t, std::int64_t, std::uint64_t, double)>& f) const {
  for (std::size_t b = 0; b < blocks_.size(); ++b) {
    if (!blocks_[b]) continue;
    const int sz = block_size(static_cast<int>(b));
    for (int i = 0; i < sz; ++i) {
      const Bucket& k = blocks_[b][static_cast<std::size_t>(i)];
      if (!k.n) continue;
      std::int64_t lo = 0, w = 0;
      bucket_range(static_cast<int>(b), i, lo, w);
      f(lo, w, k.n,
        static_cast<double>(lo) + static_cast<double>(k.offset_sum) / static_cast<double>(k.n));
    }
  }
}

double LogHistogram::quantile(double q) const {
  if (count_ == 0) return 0.0;
  if (q <= 0.0) return static_cast<double>(min_);
  if (q >= 1.0) return static_cast<double>(max_);
  auto rank = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
  rank = std::clamp<std::uint64_t>(rank, 1, count_);
  std::uint64_t seen = 0;
  double result = static_cast<double>(max_);
  bool found = false;
  for (std::size_t b = 0; b < blocks_.size() && !found; ++b) {
    if (!blocks_[b]) continue;
    const int sz = block_size(static_cast<int>(b));
    for (int i = 0; i < sz; ++i) {
      const Bucket& k = blocks_[b][static_cast<std::size_t>(i)];
      seen += k.n;
      if (k.n && seen >= rank) {
        std::int64_t lo = 0, w = 0;
        bucket_range(static_cast<int>(b), i, lo, w);
        result =
            static_cast<double>(lo) + static_cast<double>(k.offset_sum) / static_cast<double>(k.n);
        found = true;
        break;
      }
    }
  }
  return std::clamp(result, static_cast<double>(min_), static_cast<double>(max_));
}

std::uint64_t LogHistogram::count_above(double threshold) const {
  std::uint64_t n = 0;
  for_each([&](std::int64_t, std::int64_t, std::uint64_t c, double mean) {
    if (mean > threshold) n += c;
  });
  return n;
}

}  // namespace imptrack::timing
