// tracemet budget: the GUM uncertainty budget (and optionally the Monte Carlo result and the
// validation of the GUM by it) of a measurement model written in a file
// (lib/uncertainty/model_file.h, docs/formats.md "Budget model file").
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>

#include "core/error.h"
#include "core/file_util.h"
#include "core/json_reader.h"
#include "tools/cli_args.h"
#include "tools/commands.h"
#include "uncertainty/gum.h"
#include "uncertainty/model_file.h"
#include "uncertainty/monte_carlo.h"
#include "uncertainty/uncertainty_json.h"

namespace tracemet::cli {

namespace {

using namespace tracemet::uncertainty;

// Fixed Monte Carlo runs keep every trial (8 bytes per trial and output): cap them.
constexpr long long kMaxFixedTrials = 50000000;

struct BudgetCommandOptions {
  std::string model_path;
  std::optional<std::string> out_path;
  std::optional<double> coverage_probability;  // overrides the model file's options
  bool second_order_terms = false;             // on if given here or in the file
  bool monte_carlo = false;
  bool adaptive = false;   // --mc adaptive (JCGM 101 §7.9)
  long long trials = 0;    // --mc N
  std::uint64_t seed = 1;  // MonteCarloOptions default

  // UsageError for a combination or value the command line should not have given.
  void validate(double coverage) const {
    if (!monte_carlo) return;
    const double min_trials = std::ceil(1.0 / (1.0 - coverage) - 1e-9);
    if (!adaptive && (trials < min_trials || trials > kMaxFixedTrials))
      throw UsageError("budget: --mc N needs N in [" +
                       std::to_string(static_cast<long long>(min_trials)) + ", " +
                       std::to_string(kMaxFixedTrials) +
                       "] (JCGM 101 7.2.2: at least 1/(1 - p) trials for the coverage probability "
                       "p), or --mc adaptive");
  }
};

BudgetCommandOptions parse_options(const ParsedArgs& a) {
  BudgetCommandOptions o;
  if (a.positional.size() != 1) throw UsageError("budget: expected one MODEL.json argument");
  o.model_path = a.positional[0];
  o.out_path = a.get("--out");
  if (auto p = a.get("--coverage")) {
    char* end = nullptr;
    const double c = std::strtod(p->c_str(), &end);
    if (p->empty() || *end != '\0' || !(c > 0.0 && c < 1.0))
      throw UsageError("budget: --coverage expects a probability strictly between 0 and 1, got '" +
                       *p + "'");
    o.coverage_probability = c;
  }
  o.second_order_terms = a.flags.count("--second-order") > 0;
  if (auto m = a.get("--mc")) {
    o.monte_carlo = true;
    if (*m == "adaptive") {
      o.adaptive = true;
    } else {
      // An integer, also in exponent notation (JCGM 101 writes M = 10^6 as 1e6).
      char* end = nullptr;
      const double n = std::strtod(m->c_str(), &end);
      if (m->empty() || *end != '\0' || !std::isfinite(n) || n < 0.0 || n != std::floor(n))
        throw UsageError(
            "budget: --mc expects a number of trials (e.g. 200000 or 1e6) or "
            "'adaptive', got '" +
            *m + "'");
      o.trials = static_cast<long long>(std::min(n, static_cast<double>(kMaxFixedTrials + 1)));
    }
  }
  if (auto s = a.get("--seed")) {
    if (!o.monte_carlo)
      throw UsageError("budget: --seed is for the Monte Carlo run; give --mc too");
    o.seed = parse_unsigned("budget", "--seed", *s);
  }
  return o;
}

// The budget of reconstructed scan points (--scan CLOUD.ply --calib CALIB.json --points I[,J])
// goes here when lib/triangulate provides the per-point model (issue 4).
int run_scan_budget(const ParsedArgs& a) {
  (void)a;
  throw InputError(
      "budget: --scan (the budget of reconstructed points) is not yet supported; give a "
      "MODEL.json (docs/formats.md, \"Budget model file\")");
}

// Runs an engine call and prefixes its InputError / NumericalError with the model file: the
// engine knows the inputs and outputs by name, not the file they came from.
template <typename Call>
auto with_file_name(const std::string& source, Call call) {
  try {
    return call();
  } catch (const InputError& e) {
    throw InputError(source + ": " + e.what());
  } catch (const NumericalError& e) {
    throw NumericalError(source + ": " + e.what());
  }
}

std::string unit_suffix(const BudgetModel& model, const std::string& name) {
  const auto it = model.units.find(name);
  return it == model.units.end() || it->second.empty() ? "" : " " + it->second;
}

std::string dof_text(double dof) {
  if (!std::isfinite(dof)) return "inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", dof);
  return buf;
}

void print_model(const BudgetModel& model) {
  std::printf("model: %s (sha256 %s)\n", model.source.c_str(), model.sha256.c_str());
  if (!model.description.empty()) std::printf("  %s\n", model.description.c_str());
  if (!model.intermediates.empty()) {
    std::printf("intermediates at the estimates:");
    const char* separator = " ";
    for (const QuantityDefinition& d : model.intermediates) {
      std::printf("%s%s = %.10g%s", separator, d.name.c_str(), d.value_at_estimates,
                  unit_suffix(model, d.name).c_str());
      separator = ", ";
    }
    std::printf("\n");
  }
}

void print_budget(const BudgetModel& model, const OutputBudget& b, const GumOptions& options) {
  const std::string unit = unit_suffix(model, b.output);
  const std::string bracketed_unit = unit.empty() ? "" : " [" + unit.substr(1) + "]";
  std::printf("\noutput %s%s (GUM, %s)\n", b.output.c_str(), bracketed_unit.c_str(),
              options.second_order_terms ? "with second-order terms" : "first order");
  std::printf("  y = %.10g  u_c(y) = %.5g", b.estimate, b.standard_uncertainty);
  if (options.second_order_terms) std::printf(" (first order %.5g)", b.first_order_uncertainty);
  std::printf("  nu_eff = %s  k = %.4f (p = %g, nu = %s)  U = %.5g\n",
              dof_text(b.effective_dof).c_str(), b.coverage_factor, b.coverage_probability,
              dof_text(b.coverage_dof).c_str(), b.expanded_uncertainty);
  std::vector<const BudgetEntry*> entries;
  int width = 5;
  for (const BudgetEntry& e : b.entries) {
    entries.push_back(&e);
    width = std::max(width, static_cast<int>(e.input.size()));
  }
  std::stable_sort(entries.begin(), entries.end(), [](const BudgetEntry* l, const BudgetEntry* r) {
    return std::abs(l->contribution) > std::abs(r->contribution);
  });
  std::printf("  %-*s %17s %12s %6s %12s %12s %8s\n", width, "input", "estimate", "u(x_i)", "nu",
              "c_i", "u_i(y)", "share");
  for (const BudgetEntry* e : entries)
    std::printf("  %-*s %17.10g %12.4g %6s %12.4g %12.4g %7.2f%%\n", width, e->input.c_str(),
                e->estimate, e->standard_uncertainty, dof_text(e->dof).c_str(), e->sensitivity,
                e->contribution, 100.0 * e->variance_share);
  for (const CrossTerm& c : b.cross_terms)
    std::printf("  cross term %s, %s: r = %.4g, 2 c_a c_b u(a, b) = %.4g, share %.2f%%\n",
                c.input_a.c_str(), c.input_b.c_str(), c.correlation, c.value,
                100.0 * c.variance_share);
  if (!b.negligible_inputs.empty()) {
    std::printf("  flagged (u > 0 but no first-order contribution; see --second-order or --mc):");
    for (const std::string& n : b.negligible_inputs) std::printf(" %s", n.c_str());
    std::printf("\n");
  }
}

void print_monte_carlo(const MonteCarloResult& mc, const std::vector<GumValidation>& validation) {
  const MonteCarloSummary& s = mc.summary;
  std::printf("\nMonte Carlo (JCGM 101), %s, seed %llu: %lld trials in %d block%s, %s\n",
              mc.options.adaptive ? "adaptive" : "fixed number of trials",
              static_cast<unsigned long long>(mc.options.seed), s.trials, s.blocks,
              s.blocks == 1 ? "" : "s", s.converged ? "converged" : s.termination.c_str());
  for (std::size_t k = 0; k < mc.outputs.size(); ++k) {
    const MonteCarloOutput& o = mc.outputs[k];
    const GumValidation& v = validation[k];
    std::printf(
        "  %s: y = %.10g  u(y) = %.5g  %g %% symmetric interval [%.10g, %.10g]  "
        "(half-width %.5g)\n",
        o.output.c_str(), o.estimate, o.standard_uncertainty,
        100.0 * mc.options.coverage_probability, o.symmetric.low, o.symmetric.high,
        0.5 * (o.symmetric.high - o.symmetric.low));
    std::printf(
        "    validation of the GUM (JCGM 101 8, n_dig = %d): delta = %.3g, d_low = %.3g, "
        "d_high = %.3g: %s\n",
        v.significant_digits, v.numerical_tolerance, v.d_low, v.d_high,
        v.passed ? "passed" : "not validated");
  }
}

}  // namespace

int run_budget(const std::vector<std::string>& args) {
  const ParsedArgs a = parse_args(
      "budget", args, {"--mc", "--coverage", "--seed", "--out", "--scan", "--calib", "--points"},
      {"--second-order"});
  if (a.get("--scan") || a.get("--calib") || a.get("--points")) return run_scan_budget(a);
  const BudgetCommandOptions options = parse_options(a);
  if (options.out_path) check_output_path("budget", *options.out_path, {options.model_path});

  const BudgetModel model = read_budget_model(options.model_path);
  GumOptions gum_options = model.gum_options;
  if (options.coverage_probability)
    gum_options.coverage_probability = *options.coverage_probability;
  gum_options.second_order_terms = gum_options.second_order_terms || options.second_order_terms;
  options.validate(gum_options.coverage_probability);

  const GumResult gum = with_file_name(
      model.source, [&] { return propagate(model.model, model.inputs, gum_options); });
  // The engine refuses a non-finite u_c; U = k·u can still overflow for u near the limit.
  for (const OutputBudget& b : gum.budgets)
    if (!std::isfinite(b.expanded_uncertainty))
      throw NumericalError(model.source + ": output '" + b.output +
                           "': the expanded uncertainty overflows double; express the quantities "
                           "in units that keep u(y) below about 1e150");
  Json result = {
      {"schema", "tracemet.budget/1"}, {"software", std::string("tracemet ") + TRACEMET_VERSION},
      {"model", to_json(model)},       {"gum", to_json(gum)},
      {"monte_carlo", nullptr},        {"validation", nullptr}};
  std::optional<MonteCarloResult> mc;
  std::vector<GumValidation> validation;
  if (options.monte_carlo) {
    MonteCarloOptions mc_options;
    mc_options.seed = options.seed;
    mc_options.coverage_probability = gum_options.coverage_probability;
    mc_options.adaptive = options.adaptive;
    if (!options.adaptive) mc_options.trials = options.trials;
    mc = with_file_name(model.source,
                        [&] { return run_monte_carlo(model.model, model.inputs, mc_options); });
    validation = validate_gum(gum, *mc, mc_options.significant_digits);
    result["monte_carlo"] = to_json(*mc);
    result["validation"] = to_json(validation);
  }
  // Serialise (which checks every number) and write before printing: a failure leaves no file.
  if (options.out_path) write_file_atomic(*options.out_path, dump_json(result));

  print_model(model);
  for (const OutputBudget& b : gum.budgets) print_budget(model, b, gum_options);
  for (const std::string& w : gum.summary.warnings) std::printf("warning: %s\n", w.c_str());
  if (mc) {
    print_monte_carlo(*mc, validation);
    for (const std::string& w : mc->summary.warnings) std::printf("warning: %s\n", w.c_str());
  }
  if (options.out_path) std::printf("\nbudget -> %s\n", options.out_path->c_str());
  return 0;
}

}  // namespace tracemet::cli
