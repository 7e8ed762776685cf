// The CLI's one output that is not JSON: samples.csv. Every JSON view of options and results is
// the library's (formfind/json.h, optim/json.h, search/json.h), as docs/results.md describes.
#pragma once

#include <string>

#include "search/strategy.h"

namespace tensegrity::cli {

// The CSV of every sample: generation, sample, score, converged, valid, f0..f(n-1).
// Samples are given by the generation logs (the forces where the strategy keeps them).
std::string SamplesCsv(const SearchResult& result);

}  // namespace tensegrity::cli
