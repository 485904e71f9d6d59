// I/O (internal): strict tokens and numbers.
#include "text_parse.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <sstream>

namespace barymap::io::detail {

std::runtime_error cannotOpen(const std::string& what, const std::string& path) {
  const int err = errno;
  return std::runtime_error("cannot open " + what + " file '" + path + "'" +
                            (err ? std::string(": ") + std::strerror(err) : std::string()));
}

std::vector<std::string> tokenize(const std::string& line) {
  // Split at the C locale's white space, as `stream >> word` does, without a stream per line.
  const auto space = [](char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\v' || c == '\f' || c == '\r'; };
  std::vector<std::string> tokens;
  for (size_t i = 0; i < line.size();) {
    while (i < line.size() && space(line[i])) ++i;
    const size_t start = i;
    while (i < line.size() && !space(line[i])) ++i;
    if (i > start) tokens.emplace_back(line, start, i - start);
  }
  return tokens;
}

double toDouble(const std::string& token, const Location& where, const char* what) {
  const char* begin = token.c_str();
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(begin, &end);
  if (end == begin || *end != '\0')
    throw ParseError(where.prefix() + "expected a number for " + what + ", got '" + token + "'");
  if (!std::isfinite(v) || errno == ERANGE)
    throw ParseError(where.prefix() + "non-finite value '" + token + "' for " + what);
  return v;
}

std::int64_t toInt(const std::string& token, const Location& where, const char* what) {
  const char* begin = token.c_str();
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(begin, &end, 10);
  if (end == begin || *end != '\0' || errno == ERANGE)
    throw ParseError(where.prefix() + "expected an integer for " + what + ", got '" + token + "'");
  return v;
}

void expectFields(const std::vector<std::string>& tokens, size_t count, const Location& where, bool exact) {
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
