// DBC attributes: definitions (BA_DEF_), defaults (BA_DEF_DEF_) and assignments (BA_), which
// parse_dbc skips. The schedulability analysis reads its periods from them (GenMsgCycleTime),
// the frame format (VFrameFormat, CANFD_BRS) and which frames follow the control rate.
//
//   BA_DEF_ [BU_|BO_|SG_|EV_] "Name" INT min max;  HEX min max;  FLOAT min max;  STRING;
//           ENUM "a","b",...;
//   BA_DEF_DEF_ "Name" value;                       (number or "string")
//   BA_ "Name" [BU_ node | BO_ id | SG_ id signal | EV_ var] value;
//
// An ENUM value may be written as its index (Vector's tools do) or as the quoted string; both
// resolve to the index and the string. A value outside an INT/HEX/FLOAT range, an enum index out
// of range or a BA_ for an attribute never defined is reported in `errors` (the statement is
// then ignored, except an undefined attribute, which is kept and reported: many DBCs in the
// field omit the definitions). Pure function over a string_view; never throws.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "imptrack/timing/dbc.hpp"

namespace imptrack::timing {

enum class AttrObject { network, node, message, signal, env };
enum class AttrType { integer, hex, floating, string, enumeration };

struct AttrValue {
  bool is_text = false;
  double number = 0.0;  // numbers; enum index
  std::string text;     // strings; enum value name
};

struct AttributeDef {
  std::string name;
  AttrObject object = AttrObject::network;
  AttrType type = AttrType::integer;
  double min = 0.0, max = 0.0;  // INT/HEX/FLOAT (min == max == 0: unbounded, as DBC writers use it)
  std::vector<std::string> enum_values;
  std::optional<AttrValue> default_value;  // BA_DEF_DEF_
};

struct DbcAttributes {
  std::map<std::string, AttributeDef> defs;
  // Message attributes: (attribute name, BO_ identifier as written, bit 31 = extended) -> value.
  std::map<std::pair<std::string, std::uint32_t>, AttrValue> message;
  std::vector<DbcError> errors;

  // The BA_ assignment for message `key` (Message::key()), else the BA_DEF_DEF_ default, else none.
  [[nodiscard]] std::optional<AttrValue> message_value(std::string_view name,
                                                       std::uint32_t key) const;
  // True if `key` has its own BA_ assignment (not only the default).
  [[nodiscard]] bool message_assigned(std::string_view name, std::uint32_t key) const;
};

DbcAttributes parse_dbc_attributes(std::string_view text);
// Reads a DBC file; throws std::runtime_error if it cannot be read.
DbcAttributes load_dbc_attributes(const std::string& path);

}  // namespace imptrack::timing
