// I/O (internal): line-oriented parsing with file:line error messages.
#pragma once

#include <barymap/io/graph_io.hpp>

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace barymap::io::detail {

struct Location {
  std::string file;
  int line = 0;
  std::string prefix() const { return file + ":" + std::to_string(line) + ": "; }
};

std::vector<std::string> tokenize(const std::string& line);

// Strict conversions: the whole token must be a finite number; ParseError otherwise.
double toDouble(const std::string& token, const Location& where, const char* what);
std::int64_t toInt(const std::string& token, const Location& where, const char* what);

// The error for an input file that cannot be opened, naming it and why (the system's reason,
// e.g. "No such file or directory"). Call right after the failed open.
std::runtime_error cannotOpen(const std::string& what, const std::string& path);

// Throws ParseError when `tokens` has fewer than `count` fields after the tag (or, with
// `exact`, not exactly that many).
void expectFields(const std::vector<std::string>& tokens, size_t count, const Location& where, bool exact = true);

}  // namespace barymap::io::detail

#include <Eigen/Geometry>

namespace barymap::io::detail {

// A rotation from a stored quaternion: norm within 1e-6 of one is taken as is (print rounding);
// up to 0.1 off it is normalised and a warning is appended (and *normalised counted); further off,
// or zero, ParseError.
Eigen::Matrix3d rotationFromQuaternion(double qx, double qy, double qz, double qw, const Location& where,
                                       std::vector<std::string>& warnings, int* normalised = nullptr);

}  // namespace barymap::io::detail
