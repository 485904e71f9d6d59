// I/O: "did you mean" for mistyped commands, options and configuration keys.
#pragma once

#include <string>
#include <vector>

namespace barymap::io {

// Edit distance with transpositions (optimal string alignment): "mpa" is one edit from "map".
size_t editDistance(const std::string& a, const std::string& b);

// " (did you mean X?)" for the nearest of `known` when it is a plausible typo of `word` (at most
// a third of its letters edited, or `word` a prefix of it), else "".
std::string suggestion(const std::string& word, const std::vector<std::string>& known);

}  // namespace barymap::io
