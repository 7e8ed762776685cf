// JSON views of the toolkit's results, as documented in docs/results.md.
#pragma once

#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "formfind/equilibrium.h"
#include "formfind/evaluation.h"
#include "formfind/structure.h"
#include "search/strategy.h"
#include "step/step_check.h"

namespace tensegrity::cli {

// A double as JSON: null for NaN and infinities.
nlohmann::json Number(double value);
nlohmann::json Vector(const Eigen::VectorXd& values);
nlohmann::json Points(const Positions& positions);  // [[x, y, z], ...]

// The `model` object: name, node names, start nodes, rods, cables and their parameters, faces.
nlohmann::json ModelJson(const Structure& structure, const std::string& name);

// An equilibrium with its evaluation (evaluation may be empty: score etc. written as null).
nlohmann::json EquilibriumJson(const Structure& structure, const Eigen::VectorXd& forces,
                               const EquilibriumResult& equilibrium, const Evaluation* evaluation,
                               const RodClearance* clearance);

// A search result: strategy, termination, best, generations, counts.
nlohmann::json SearchResultJson(const Structure& structure, const SearchProblem& problem,
                                const SearchResult& result);

// The executable-step checks' report (step/step_check.h): which checks were on, the verdict and
// every margin; NaN fields as null.
nlohmann::json StepReportJson(const StepReport& report);
// The options of the step checks (for the result's record of how it was made).
nlohmann::json StepCheckOptionsJson(const StepCheckOptions& options, double min_node_height);

// The CSV of every sample: generation, sample, score, converged, valid, f0..f(n-1).
// Samples are given by the generation logs; forces are not kept per sample by the strategy, so
// this writes the scores and flags only.
std::string SamplesCsv(const SearchResult& result);

// Serialises with 17 significant digits so doubles round-trip.
std::string Dump(const nlohmann::json& json);

}  // namespace tensegrity::cli
