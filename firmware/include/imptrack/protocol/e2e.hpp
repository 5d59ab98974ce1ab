// E2E receiver: per-cycle evaluation of one periodic message and a windowed state machine, in
// the manner of AUTOSAR E2E (profile check + E2E_SM).
//
// check(): called once per receiver cycle, also when nothing arrived, with what arrived (if
// anything): the decode result (length + CRC) and the alive counter. Results:
//   kOk            counter advanced by exactly 1
//   kOkSomeLost    advanced by 2 .. max_delta (1 to max_delta - 1 frames lost)
//   kRepeated      same counter as the last accepted frame (duplicate or stale sender)
//   kWrongSequence advanced by more than max_delta (or went backwards)
//   kCrcError      the frame failed its length or CRC check
//   kNoNewData     nothing arrived this cycle
// The first frame after construction or reset is kOk (no history to compare with).
//
// The state machine (NODATA -> INIT -> VALID <-> INVALID) keeps the last `window` results and
// counts ok (kOk, kOkSomeLost) and errors (every other result):
//   NODATA  until the first frame that passes its CRC           -> INIT
//   INIT    ok >= min_ok_init and errors <= max_error_init      -> VALID
//   VALID   errors > max_error_valid                            -> INVALID
//   INVALID ok >= min_ok_invalid and errors <= max_error_invalid -> VALID
// Only VALID data may be used for control. Execution context: the control task, once per cycle.
#pragma once

#include <cstdint>

#include "imptrack/protocol/messages.hpp"

namespace imptrack::protocol {

enum class E2ECheck : std::uint8_t {
  kOk,
  kOkSomeLost,
  kRepeated,
  kWrongSequence,
  kCrcError,
  kNoNewData,
};

enum class E2EState : std::uint8_t { kNoData, kInit, kValid, kInvalid };

constexpr const char* to_string(E2ECheck c) noexcept {
  switch (c) {
    case E2ECheck::kOk: return "OK";
    case E2ECheck::kOkSomeLost: return "OK_SOME_LOST";
    case E2ECheck::kRepeated: return "REPEATED";
    case E2ECheck::kWrongSequence: return "WRONG_SEQUENCE";
    case E2ECheck::kCrcError: return "CRC_ERROR";
    case E2ECheck::kNoNewData: return "NO_NEW_DATA";
  }
  return "?";
}

constexpr const char* to_string(E2EState s) noexcept {
  switch (s) {
    case E2EState::kNoData: return "NODATA";
    case E2EState::kInit: return "INIT";
    case E2EState::kValid: return "VALID";
    case E2EState::kInvalid: return "INVALID";
  }
  return "?";
}

struct E2EConfig {
  std::uint8_t max_delta = 2;  // counter jumps up to this are OK_SOME_LOST
  std::uint8_t window = 4;     // results kept, 1..16
  std::uint8_t min_ok_init = 2;
  std::uint8_t max_error_init = 0;
  std::uint8_t max_error_valid = 1;  // one bad cycle in the window is tolerated
  std::uint8_t min_ok_invalid = 3;
  std::uint8_t max_error_invalid = 0;

  [[nodiscard]] constexpr bool valid() const noexcept {
    return window >= 1 && window <= 16 && max_delta >= 1 && max_delta < kCounterModulo &&
           min_ok_init <= window && min_ok_invalid <= window;
  }
};

class E2EReceiver {
 public:
  constexpr explicit E2EReceiver(const E2EConfig& cfg = {}) noexcept : cfg_(cfg) {}

  // One receiver cycle. `arrived`: a frame came this cycle; `decoded`: its decode result;
  // `counter`: its alive counter (ignored unless decoded == kOk).
  constexpr E2ECheck check(bool arrived, DecodeError decoded, std::uint8_t counter) noexcept {
    E2ECheck r = E2ECheck::kNoNewData;
    if (arrived) {
      if (decoded != DecodeError::kOk) {
        r = E2ECheck::kCrcError;
      } else if (!have_last_) {
        r = E2ECheck::kOk;
      } else {
        const auto delta =
            static_cast<std::uint8_t>((counter - last_counter_ + kCounterModulo) % kCounterModulo);
        if (delta == 0) {
          r = E2ECheck::kRepeated;
        } else if (delta == 1) {
          r = E2ECheck::kOk;
        } else if (delta <= cfg_.max_delta) {
          r = E2ECheck::kOkSomeLost;
        } else {
          r = E2ECheck::kWrongSequence;
        }
      }
      // A frame that passed its CRC re-synchronises the counter, whatever the result, so a
      // sender restart costs one WRONG_SEQUENCE, not a permanent error.
      if (decoded == DecodeError::kOk) {
        last_counter_ = counter;
        have_last_ = true;
      }
    }
    push(r);
    step_state(arrived && decoded == DecodeError::kOk);
    return r;
  }

  constexpr void reset() noexcept {
    have_last_ = false;
    history_ = 0;
    count_ = 0;
    state_ = E2EState::kNoData;
  }

  [[nodiscard]] constexpr E2EState state() const noexcept { return state_; }
  [[nodiscard]] constexpr bool valid() const noexcept { return state_ == E2EState::kValid; }
  [[nodiscard]] constexpr std::uint8_t ok_in_window() const noexcept { return ok_; }
  [[nodiscard]] constexpr std::uint8_t errors_in_window() const noexcept { return err_; }

 private:
  constexpr void push(E2ECheck r) noexcept {
    const bool ok = r == E2ECheck::kOk || r == E2ECheck::kOkSomeLost;
    // history_: bit i = result i cycles ago was ok; count_ results held (<= window).
    history_ = static_cast<std::uint16_t>((static_cast<unsigned>(history_) << 1) | (ok ? 1u : 0u));
    if (count_ < cfg_.window) ++count_;
    const std::uint16_t mask =
        static_cast<std::uint16_t>(cfg_.window >= 16 ? 0xFFFFu : ((1u << cfg_.window) - 1u));
    const std::uint16_t held =
        static_cast<std::uint16_t>(count_ >= 16 ? 0xFFFFu : ((1u << count_) - 1u));
    const auto bits = static_cast<std::uint16_t>(history_ & mask & held);
    ok_ = popcount16(bits);
    err_ = static_cast<std::uint8_t>(count_ - ok_);
  }

  constexpr void step_state(bool good_frame) noexcept {
    switch (state_) {
      case E2EState::kNoData:
        if (good_frame) state_ = E2EState::kInit;
        if (state_ == E2EState::kInit) {
          // keep only this cycle's result in the window: INIT starts counting afresh
          history_ = 1;
          count_ = 1;
          ok_ = 1;
          err_ = 0;
        }
        [[fallthrough]];
      case E2EState::kInit:
        if (state_ == E2EState::kInit && ok_ >= cfg_.min_ok_init && err_ <= cfg_.max_error_init) {
          state_ = E2EState::kValid;
        }
        break;
      case E2EState::kValid:
        if (err_ > cfg_.max_error_valid) state_ = E2EState::kInvalid;
        break;
      case E2EState::kInvalid:
        if (ok_ >= cfg_.min_ok_invalid && err_ <= cfg_.max_error_invalid) state_ = E2EState::kValid;
        break;
    }
  }

  static constexpr std::uint8_t popcount16(std::uint16_t v) noexcept {
    std::uint8_t n = 0;
    for (; v != 0; v = static_cast<std::uint16_t>(v & (v - 1u))) ++n;
    return n;
  }

  E2EConfig cfg_;
  std::uint8_t last_counter_ = 0;
  bool have_last_ = false;
  std::uint16_t history_ = 0;
  std::uint8_t count_ = 0;
  std::uint8_t ok_ = 0;
  std::uint8_t err_ = 0;
  E2EState state_ = E2EState::kNoData;
};

}  // namespace imptrack::protocol
