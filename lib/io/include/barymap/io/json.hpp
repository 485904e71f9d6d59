// I/O: a small JSON value for reports (no external dependency).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace barymap::io {

// The shortest decimal text (6 to 17 significant digits) that reads back as the same double: what
// the report and config_used.yaml write, so a value copied from either reproduces a run.
std::string roundTripText(double v);

class Json {
 public:
  enum class Type { Null, Bool, Number, Integer, String, Array, Object };
  Json() = default;
  Json(bool b) : type_(Type::Bool), bool_(b) {}
  Json(double d) : type_(Type::Number), number_(d) {}
  Json(int i) : type_(Type::Integer), integer_(i) {}
  Json(std::int64_t i) : type_(Type::Integer), integer_(i) {}
  Json(std::size_t i) : type_(Type::Integer), integer_(static_cast<std::int64_t>(i)) {}
  Json(const char* s) : type_(Type::String), string_(s) {}
  Json(std::string s) : type_(Type::String), string_(std::move(s)) {}

  static Json array();
  static Json object();
  // Object member (insertion order kept); turns a null value into an object.
  Json& operator[](const std::string& key);
  // Appends to an array; turns a null value into an array.
  Json& push(Json value);

  std::string dump(int indent = 2) const;

 private:
  void dumpTo(std::string& out, int indent, int depth) const;
  Type type_ = Type::Null;
  bool bool_ = false;
  double number_ = 0.0;
  std::int64_t integer_ = 0;
  std::string string_;
  std::vector<Json> items_;
  std::vector<std::pair<std::string, Json>> members_;
};

}  // namespace barymap::io
