// A general DBC reader: BO_ (messages) and SG_ (signals) with start bit, length, byte order
// (@1 Intel, @0 Motorola), sign (+/-), (factor,offset), [min|max], "unit" and receivers,
// multiplexor (M) and multiplexed (m<n>) signals. Every other statement (VAL_, CM_, BA_, ...)
// is skipped and counted. The parser is a pure function over a string_view and never throws.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace imptrack::timing {

enum class ByteOrder { intel, motorola };

struct Signal {
  std::string name;
  unsigned start_bit =
      0;                // DBC numbering: Intel = LSB position, Motorola = MSB position (sawtooth)
  unsigned length = 1;  // 1..64
  ByteOrder order = ByteOrder::intel;
  bool is_signed = false;
  double factor = 1.0;
  double offset = 0.0;
  double minimum = 0.0;
  double maximum = 0.0;
  std::string unit;
  std::vector<std::string> receivers;
  bool is_multiplexer = false;          // "M"
  std::optional<std::uint64_t> mux_id;  // "m<n>": present only when the multiplexer equals n

  // Raw (unscaled) value, sign-extended if signed. Bits beyond `len` bytes read as 0.
  [[nodiscard]] std::int64_t raw(std::span<const std::uint8_t> data) const noexcept;
  [[nodiscard]] std::uint64_t raw_unsigned(std::span<const std::uint8_t> data) const noexcept;
  [[nodiscard]] double physical(std::span<const std::uint8_t> data) const noexcept;
  // True if every bit of the signal lies inside `len` bytes.
  [[nodiscard]] bool fits(std::size_t len) const noexcept;
  // Integer factor and offset: cantools prints such signals as integers.
  [[nodiscard]] bool integral_scaling() const noexcept;
};

struct Message {
  std::uint32_t id = 0;   // without the extended flag
  bool extended = false;  // DBC: bit 31 of the BO_ identifier
  std::string name;
  unsigned dlc = 0;
  std::string sender;
  std::vector<Signal> signals;

  [[nodiscard]] const Signal* find_signal(std::string_view name) const noexcept;
  [[nodiscard]] std::uint32_t key() const { return id | (extended ? 0x80000000u : 0u); }
};

struct DbcError {
  std::size_t line = 0;
  std::string reason;
};

struct Dbc {
  std::vector<Message> messages;
  std::map<std::string, std::size_t> skipped;  // keyword -> statements skipped (VAL_, CM_, ...)
  std::vector<DbcError> errors;                // malformed BO_/SG_ lines (parsing goes on)

  [[nodiscard]] const Message* find(std::uint32_t key) const noexcept;
  [[nodiscard]] const Message* find_by_name(std::string_view name) const noexcept;
};

// Parses a whole DBC text.
Dbc parse_dbc(std::string_view text);

// Single-line parsers (what parse_dbc uses; exposed for tests and fuzzing).
// They never read outside `line` and return std::nullopt with `error` set on malformed input.
std::optional<Message> parse_bo_line(std::string_view line, std::string* error = nullptr);
std::optional<Signal> parse_sg_line(std::string_view line, std::string* error = nullptr);

// Reads and parses a DBC file; throws std::runtime_error if the file cannot be read.
Dbc load_dbc(const std::string& path);

}  // namespace imptrack::timing
