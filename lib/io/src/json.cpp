// I/O: JSON serialisation for reports.
#include <barymap/io/json.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>

namespace barymap::io {

Json Json::array() {
  Json j;
  j.type_ = Type::Array;
  return j;
}
Json Json::object() {
  Json j;
  j.type_ = Type::Object;
  return j;
}

Json& Json::operator[](const std::string& key) {
  if (type_ == Type::Null) type_ = Type::Object;
  if (type_ != Type::Object) throw std::logic_error("Json: not an object");
  for (auto& [k, v] : members_)
    if (k == key) return v;
  members_.emplace_back(key, Json());
  return members_.back().second;
}

Json& Json::push(Json value) {
  if (type_ == Type::Null) type_ = Type::Array;
  if (type_ != Type::Array) throw std::logic_error("Json: not an array");
  items_.push_back(std::move(value));
  return items_.back();
}

namespace {
// The length of the valid UTF-8 sequence at s[k] (1-4), or 0 when it is not one (overlong forms,
// surrogates and code points beyond U+10FFFF are not).
size_t utf8Length(const std::string& s, size_t k) {
  const auto b = [&](size_t i) { return static_cast<unsigned char>(s[i]); };
  const unsigned char c = b(k);
  size_t n = 0;
  std::uint32_t cp = 0;
  if (c < 0x80) return 1;
  if (c >= 0xc2 && c <= 0xdf)
    n = 2, cp = c & 0x1f;
  else if (c >= 0xe0 && c <= 0xef)
    n = 3, cp = c & 0x0f;
  else if (c >= 0xf0 && c <= 0xf4)
    n = 4, cp = c & 0x07;
  else
    return 0;
  if (k + n > s.size()) return 0;
  for (size_t i = 1; i < n; ++i) {
    if ((b(k + i) & 0xc0) != 0x80) return 0;
    cp = (cp << 6) | (b(k + i) & 0x3f);
  }
  if ((n == 3 && cp < 0x800) || (n == 4 && cp < 0x10000) || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) return 0;
  return n;
}

// A JSON string: control characters escaped; bytes that are not UTF-8 (a file name in another
// encoding) replaced by U+FFFD, so that the document is always valid.
void escape(std::string& out, const std::string& s) {
  out += '"';
  for (size_t k = 0; k < s.size();) {
    const unsigned char c = static_cast<unsigned char>(s[k]);
    const size_t n = utf8Length(s, k);
    if (n == 0) {
      out += "\\ufffd";
      ++k;
      continue;
    }
    if (n > 1) {
      out.append(s, k, n);
      k += n;
      continue;
    }
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += static_cast<char>(c);
        }
    }
    ++k;
  }
  out += '"';
}
}  // namespace

std::string roundTripText(double v) {
  char text[32];
  for (int precision = 6; precision <= 17; ++precision) {
    std::snprintf(text, sizeof text, "%.*g", precision, v);
    if (std::strtod(text, nullptr) == v) break;
  }
  return text;
}

void Json::dumpTo(std::string& out, int indent, int depth) const {
  const std::string pad(static_cast<size_t>(indent * (depth + 1)), ' ');
  const std::string pad_close(static_cast<size_t>(indent * depth), ' ');
  const char* nl = indent > 0 ? "\n" : "";
  switch (type_) {
    case Type::Null: out += "null"; break;
    case Type::Bool: out += bool_ ? "true" : "false"; break;
    case Type::Integer: out += std::to_string(integer_); break;
    case Type::Number: {
      if (!std::isfinite(number_)) {
        out += "null";
        break;
      }
      out += roundTripText(number_);
      break;
    }
    case Type::String: escape(out, string_); break;
    case Type::Array:
      if (items_.empty()) {
        out += "[]";
        break;
      }
      out += "[";
      out += nl;
      for (size_t k = 0; k < items_.size(); ++k) {
        out += pad;
        items_[k].dumpTo(out, indent, depth + 1);
        if (k + 1 < items_.size()) out += ",";
        out += nl;
      }
      out += pad_close + "]";
      break;
    case Type::Object:
      if (members_.empty()) {
        out += "{}";
        break;
      }
      out += "{";
      out += nl;
      for (size_t k = 0; k < members_.size(); ++k) {
        out += pad;
        escape(out, members_[k].first);
        out += indent > 0 ? ": " : ":";
        members_[k].second.dumpTo(out, indent, depth + 1);
        if (k + 1 < members_.size()) out += ",";
        out += nl;
      }
      out += pad_close + "}";
      break;
  }
}

std::string Json::dump(int indent) const {
  std::string out;
  dumpTo(out, indent, 0);
  out += '\n';
  return out;
}

}  // namespace barymap::io
