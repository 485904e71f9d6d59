// I/O (internal): strict tokens and numbers.
#include "text_parse.hpp"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <sstream>

namespace barymap::io::detail {

std::runtime_error cannotOpen(const std::string& what, const std::string& path) {
  const int err = errno;
  return std::runtime_error("cannot open " + what + " file '" + path + "'" +
                            (err ? std::string(": ") + std::strerror(err) : std::string()));
}

std::vector<std::string_view> tokenize(std::string_view line) {
  // Split at the C locale's white space, as `stream >> word` does, without a stream per line.
  const auto space = [](char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\v' || c == '\f' || c == '\r'; };
  std::vector<std::string_view> tokens;
  for (size_t i = 0; i < line.size();) {
    while (i < line.size() && space(line[i])) ++i;
    const size_t start = i;
    while (i < line.size() && !space(line[i])) ++i;
    if (i > start) tokens.push_back(line.substr(start, i - start));
  }
  return tokens;
}

namespace {

// from_chars takes no '+' sign; strtod and strtoll do (but not "+-1").
const char* skipPlus(const char* begin, const char* end) {
  return end - begin >= 2 && begin[0] == '+' && begin[1] != '-' ? begin + 1 : begin;
}

}  // namespace

double toDouble(std::string_view token, const Location& where, const char* what) {
  // std::from_chars: correctly rounded as strtod is, several times faster (most of a graph's parse).
  const char* end = token.data() + token.size();
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(skipPlus(token.data(), end), end, v);
  if (ec == std::errc::invalid_argument || ptr != end)
    throw ParseError(where.prefix() + "expected a number for " + what + ", got '" + std::string(token) + "'");
  if (ec == std::errc::result_out_of_range || !std::isfinite(v))
    throw ParseError(where.prefix() + "non-finite value '" + std::string(token) + "' for " + what);
  return v;
}

std::int64_t toInt(std::string_view token, const Location& where, const char* what) {
  const char* end = token.data() + token.size();
  std::int64_t v = 0;
  const auto [ptr, ec] = std::from_chars(skipPlus(token.data(), end), end, v);
  if (ec != std::errc() || ptr != end)
    throw ParseError(where.prefix() + "expected an integer for " + what + ", got '" + std::string(token) + "'");
  return v;
}

void expectFields(const std::vector<std::string_view>& tokens, size_t count, const Location& where, bool exact) {
  const size_t have = tokens.size() - 1;
  if (have < count || (exact && have != count)) {
    std::ostringstream msg;
    msg << where.prefix() << tokens[0] << " needs " << count << " fields, found " << have
        << (have < count ? " (truncated line?)" : "");
    throw ParseError(msg.str());
  }
}

}  // namespace barymap::io::detail

namespace barymap::io::detail {

Eigen::Matrix3d rotationFromQuaternion(double qx, double qy, double qz, double qw, const Location& where,
                                       std::vector<std::string>& warnings, int* normalised) {
  Eigen::Quaterniond q(qw, qx, qy, qz);
  const double norm = q.norm();
  if (!(std::abs(norm - 1.0) <= 0.1)) {
    std::ostringstream msg;
    msg << where.prefix() << "quaternion norm " << norm << " is too far from 1 to be a rotation";
    throw ParseError(msg.str());
  }
  if (std::abs(norm - 1.0) > 1e-6) {
    std::ostringstream msg;
    msg << where.prefix() << "quaternion norm " << norm << " normalised";
    warnings.push_back(msg.str());
    if (normalised) ++*normalised;
  }
  q.normalize();
  return q.toRotationMatrix();
}

}  // namespace barymap::io::detail
