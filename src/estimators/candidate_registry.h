// The registry of initial-candidate sources: `candidates.source=NAME` picks one for `ris`,
// `restir` and `restir-bvh` (docs/extending.md: a new source is one file and one line in
// candidate_registry.cpp).
#pragma once
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "estimators/restir.h"

namespace restir {

struct CandidateSourceEntry {
  std::string name;     // the value of `candidates.source`
  std::string summary;  // one line, for errors and docs
  /// RIS or ReSTIR (as the options say) over the source, its own keys read from params.
  std::function<std::unique_ptr<Estimator>(const RenderContext&, const RestirOptions&, Params&)> make;
};

/// Every registered source, built-in ones first.
const std::vector<CandidateSourceEntry>& candidateSources();

/// Adds a source (for tests and code outside src/); call it before rendering. Throws
/// std::logic_error when the name is taken.
void registerCandidateSource(CandidateSourceEntry entry);

/// The estimator over the source named by `candidates.source` (default `defaultSource`);
/// InputError for a name no entry has.
std::unique_ptr<Estimator> makeWithCandidateSource(const RenderContext& ctx, const RestirOptions& opt, Params& params,
                                                   const std::string& defaultSource);

}  // namespace restir
