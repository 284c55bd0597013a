#pragma once
// CSV fields for every CSV this project writes (the recording's export, the analysis tables).
#include <string>
#include <string_view>

namespace tsmpc::recording {

// RFC 4180: a field is quoted only when it holds a comma, a quote or a line break, and an
// embedded quote is doubled.
inline std::string csv_field(std::string_view v) {
  if (v.find_first_of(",\"\r\n") == std::string_view::npos) return std::string(v);
  std::string q;
  q.reserve(v.size() + 2);
  q += '"';
  for (char c : v) {
    if (c == '"') q += '"';
    q += c;
  }
  q += '"';
  return q;
}

}  // namespace tsmpc::recording
