// I/O (internal): line-oriented parsing with file:line error messages.
#pragma once

#include <barymap/io/graph_io.hpp>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace barymap::io::detail {

struct Location {
  std::string file;
  int line = 0;
  std::string prefix() const { return file + ":" + std::to_string(line) + ": "; }
};

// The white-space separated words of a line, as views into it (valid while the line is).
std::vector<std::string_view> tokenize(std::string_view line);

// Strict conversions: the whole token must be a finite number; ParseError otherwise.
// Numbers as strtod and strtoll read them in the C locale (a leading '+' too), hexadecimal
// floats apart.
double toDouble(std::string_view token, const Location& where, const char* what);
std::int64_t toInt(std::string_view token, const Location& where, const char* what);

// The error for an input file that cannot be opened, naming it and why (the system's reason,
// e.g. "No such file or directory"). Call right after the failed open.
std::runtime_error cannotOpen(const std::string& what, const std::string& path);

// Throws ParseError when `tokens` has fewer than `count` fields after the tag (or, with
// `exact`, not exactly that many).
void expectFields(const std::vector<std::string_view>& tokens, size_t count, const Location& where, bool exact = true);

}  // namespace barymap::io::detail

#include <Eigen/Geometry>

namespace barymap::io::detail {

// A rotation from a stored quaternion: norm within 1e-6 of one is taken as is (print rounding);
// up to 0.1 off it is normalised and a warning is appended (and *normalised counted); further off,
// or zero, ParseError.
Eigen::Matrix3d rotationFromQuaternion(double qx, double qy, double qz, double qw, const Location& where,
                                       std::vector<std::string>& warnings, int* normalised = nullptr);

}  // namespace barymap::io::detail
