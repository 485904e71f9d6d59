// App: a small command-line parser shared by the subcommands (no algorithm lives in app/).
#pragma once

#include <barymap/io/suggest.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace barymap::app {

using io::suggestion;

// A usage error: printed with the subcommand's usage line, exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Splits argv into positionals and --options. `valued` lists the options that take a value
// (given as "--name value" or "--name=value"); `flags` those that do not. Anything else is a
// UsageError naming it.
struct Args {
  std::vector<std::string> positionals;
  std::map<std::string, std::string> values;            // the last value of each option
  std::map<std::string, std::vector<std::string>> all;  // every value, in order (repeatable)
  std::map<std::string, bool> flags;

  Args(int argc, char** argv, int first, const std::vector<std::string>& valued,
       const std::vector<std::string>& flag_names) {
    for (int k = first; k < argc; ++k) {
      std::string a = argv[k];
      if (a.size() > 1 && a[0] == '-' && !(a.size() > 1 && (isdigit(a[1]) || a[1] == '.'))) {
        std::string name = a, value;
        const auto eq = a.find('=');
        if (eq != std::string::npos) name = a.substr(0, eq), value = a.substr(eq + 1);
        bool is_valued = false, is_flag = false;
        for (const auto& v : valued) is_valued |= (v == name);
        for (const auto& f : flag_names) is_flag |= (f == name);
        if (is_flag && eq == std::string::npos) {
          flags[name] = true;
        } else if (is_valued) {
          if (eq == std::string::npos) {
            if (k + 1 >= argc) throw UsageError("option " + name + " needs a value");
            value = argv[++k];
          }
          values[name] = value;
          all[name].push_back(value);
        } else {
          std::vector<std::string> known = valued;
          known.insert(known.end(), flag_names.begin(), flag_names.end());
          throw UsageError("unknown option '" + name + "'" + suggestion(name, known));
        }
      } else {
        positionals.push_back(a);
      }
    }
  }
  bool has(const std::string& name) const { return values.count(name) || flags.count(name); }
  std::string get(const std::string& name, const std::string& fallback = "") const {
    const auto it = values.find(name);
    return it == values.end() ? fallback : it->second;
  }
  long long getInt(const std::string& name, long long fallback) const {
    const auto it = values.find(name);
    if (it == values.end()) return fallback;
    size_t used = 0;
    long long v = 0;
    try {
      v = std::stoll(it->second, &used);
    } catch (...) {
      used = 0;
    }
    if (used != it->second.size() || it->second.empty())
      throw UsageError("option " + name + " expects an integer, got '" + it->second + "'");
    return v;
  }
  // The same, and within [lo, hi]; a usage error naming the option and its range otherwise.
  long long getInt(const std::string& name, long long fallback, long long lo, long long hi) const {
    const long long v = getInt(name, fallback);
    if (v < lo || v > hi)
      throw UsageError("option " + name + " must be an integer from " + std::to_string(lo) + " to " +
                       std::to_string(hi) + ", got '" + get(name) + "'");
    return v;
  }
  double getDouble(const std::string& name, double fallback, double lo, double hi) const {
    const double v = getDouble(name, fallback);
    if (!(v >= lo && v <= hi)) {
      char range[96];
      std::snprintf(range, sizeof range, "%g to %g", lo, hi);
      throw UsageError("option " + name + " must be a number from " + range + ", got '" + get(name) + "'");
    }
    return v;
  }
  double getDouble(const std::string& name, double fallback) const {
    const auto it = values.find(name);
    if (it == values.end()) return fallback;
    size_t used = 0;
    double v = 0;
    try {
      v = std::stod(it->second, &used);
    } catch (...) {
      used = 0;
    }
    if (used != it->second.size() || it->second.empty() || !std::isfinite(v))
      throw UsageError("option " + name + " expects a number, got '" + it->second + "'");
    return v;
  }
};

// One of a fixed set of words for `option`: a usage error naming the value, the choices and the
// nearest one otherwise.
template <class T>
T choice(const std::string& option, const std::string& value, const std::vector<std::pair<std::string, T>>& choices) {
  std::vector<std::string> words;
  for (const auto& [word, v] : choices) {
    if (word == value) return v;
    words.push_back(word);
  }
  std::string list;
  for (size_t k = 0; k < words.size(); ++k) list += (k ? k + 1 == words.size() ? " or " : ", " : "") + words[k];
  throw UsageError(option + " " + value + ": expected " + list + suggestion(value, words));
}

// Runs a subcommand body with the shared error policy: --help prints `help` (exit 0), a
// UsageError prints the message and where the help is (exit 2), any other error prints the
// message (exit 1).
inline std::string usageLine(const std::string& help) {
  const auto start = help.rfind("usage: ", 0) == 0 ? 7 : 0;
  const auto end = help.find("\n\n");
  return help.substr(start, end == std::string::npos ? std::string::npos : end - start);
}

template <class Body>
int runCommand(const char* name, const char* help, int argc, char** argv, Body body) {
  for (int k = 2; k < argc; ++k) {
    const std::string a = argv[k];
    if (a == "--help" || a == "-h") {
      std::cout << help;
      return 0;
    }
  }
  try {
    return body();
  } catch (const UsageError& e) {
    std::cerr << "barymap " << name << ": " << e.what() << "\n"
              << "usage: " << usageLine(help) << "; `barymap " << name << " --help` for every option\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "barymap " << name << ": " << e.what() << "\n";
    return 1;
  }
}

int runOptimize(int argc, char** argv);
int runEval(int argc, char** argv);
int runSimulateGraph(int argc, char** argv);
int runMap(int argc, char** argv);
int runMapChunk(int argc, char** argv);
int runMerge(int argc, char** argv);
int runVerify(int argc, char** argv);
int runAssemble(int argc, char** argv);
int runSimulate(int argc, char** argv);

}  // namespace barymap::app
