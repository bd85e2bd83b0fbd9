#include "uncertainty/model_file.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <set>

#include "core/error.h"
#include "core/file_util.h"
#include "core/sha256.h"
#include "uncertainty/uncertainty_json.h"

namespace tracemet::uncertainty {

namespace {

// How the expressions are evaluated: one array of slots, the model's inputs first, then every
// definition in dependency order; each step reads its variables from the slots.
struct EvaluationPlan {
  struct Step {
    Expression expression;
    std::vector<int> slot_of_variable;
    int slot = 0;
  };
  int num_inputs = 0;
  int num_slots = 0;
  std::vector<Step> steps;
  std::vector<int> output_slots;
};

// The functor of the Model (model.h convention).
struct ExpressionModel {
  std::shared_ptr<const EvaluationPlan> plan;

  template <typename T>
  bool operator()(const T* x, T* y) const {
    std::vector<T> slots(static_cast<std::size_t>(plan->num_slots));
    std::copy(x, x + plan->num_inputs, slots.begin());
    for (const EvaluationPlan::Step& s : plan->steps)
      slots[s.slot] = s.expression.evaluate(slots.data(), s.slot_of_variable);
    for (std::size_t k = 0; k < plan->output_slots.size(); ++k) y[k] = slots[plan->output_slots[k]];
    return true;
  }
};

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] != b[j - 1] ? 1 : 0)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

std::string number_text(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

// Reads the whole file; every name defined anywhere goes through define() so that it is
// checked and unique.
class ModelFileReader {
 public:
  ModelFileReader(const Json& json, std::string source) : json_(json), source_(std::move(source)) {}

  BudgetModel run() {
    JsonObjectReader r(json_, source_);
    const std::string schema = schema_of(json_);
    if (schema != kBudgetModelSchema)
      throw InputError(source_ + ": not a budget model file (schema must be \"" +
                       kBudgetModelSchema + "\", got " +
                       (r.has("schema") ? r.raw("schema").dump() : std::string("none")) + ")");
    (void)r.raw("schema");
    const std::string description = r.string_or("description", "");
    read_inputs(r.raw("inputs"));
    if (r.has("covariance_blocks")) read_blocks(r.raw("covariance_blocks"));
    if (r.has("correlations")) read_correlations(r.raw("correlations"));
    if (r.has("intermediates")) read_definitions(r.raw("intermediates"), "intermediates", false);
    read_definitions(r.raw("outputs"), "outputs", true);
    GumOptions options;
    if (r.has("options")) options = read_options(r.object("options"));
    r.finish();
    // (Also keeps an empty V(X) away from the engine's eigen-decomposition.)
    if (input_names_.empty())
      throw InputError(source_ +
                       ": inputs: the model has no inputs (give at least one input or covariance "
                       "block)");
    try {
      inputs_.validate();
    } catch (const InputError& e) {
      throw InputError(source_ + (r.has("correlations") ? ": correlations: " : ": inputs: ") +
                       e.what());
    }

    const std::shared_ptr<const EvaluationPlan> plan = build_plan();
    check_all_used(*plan);
    evaluate_at_estimates(*plan);

    std::vector<std::string> output_names;
    for (const QuantityDefinition& d : outputs_) output_names.push_back(d.name);
    std::vector<QuantityDefinition> intermediates;
    for (int i : order_)
      if (!definitions_[i].second) intermediates.push_back(definitions_[i].first);
    return BudgetModel{source_,
                       "",
                       description,
                       std::move(inputs_),
                       input_names_,
                       std::move(units_),
                       std::move(intermediates),
                       outputs_,
                       options,
                       Model(input_names_, output_names, ExpressionModel{plan})};
  }

 private:
  std::string path(const std::string& section, const std::string& key) const {
    return source_ + ": " + section + "." + key;
  }

  void define(const std::string& name, const std::string& where) {
    if (!is_valid_name(name))
      throw InputError(
          where + ": '" + name +
          "' is not a valid name (letters, digits and '_', not starting with a digit)");
    if (is_reserved_name(name))
      throw InputError(where + ": '" + name +
                       "' is reserved (a function or constant of the expression language)");
    const auto [it, inserted] = defined_at_.emplace(name, where);
    if (!inserted)
      throw InputError(where + ": the name '" + name + "' is already used at " + it->second);
  }

  // Optional "unit" and "description" strings of an object; removed from `copy`.
  void take_annotations(Json& copy, const std::string& where, const std::string& name,
                        std::string* description) {
    for (const char* key : {"unit", "description"}) {
      if (!copy.contains(key)) continue;
      if (!copy[key].is_string())
        throw InputError(where + "." + key + ": expected a string, got " + copy[key].dump());
      if (std::string(key) == "unit")
        units_[name] = copy[key].get<std::string>();
      else if (description)
        *description = copy[key].get<std::string>();
      copy.erase(key);
    }
  }

  void read_inputs(const Json& inputs) {
    if (!inputs.is_object())
      throw InputError(source_ + ": inputs: expected an object {name: {estimate, ...}}");
    for (auto it = inputs.begin(); it != inputs.end(); ++it) {
      const std::string where = path("inputs", it.key());
      define(it.key(), where);
      if (!it.value().is_object()) throw InputError(where + ": expected a JSON object");
      Json copy = it.value();
      if (copy.contains("name"))
        throw InputError(where + ".name: the input's name is its key; remove this field");
      take_annotations(copy, where, it.key(), nullptr);
      copy["name"] = it.key();
      InputQuantity q;
      try {
        q = input_quantity_from_json(copy, where);
      } catch (const InputError& e) {
        // Most messages already start with `where`; from_observations' do not.
        const std::string what = e.what();
        throw InputError(what.rfind(source_, 0) == 0 ? what : where + ": " + what);
      }
      // V(X) holds u²: a u beyond ~1e154 would overflow it.
      if (!std::isfinite(q.standard_uncertainty * q.standard_uncertainty))
        throw InputError(where + ": the standard uncertainty " +
                         number_text(q.standard_uncertainty) +
                         " is too large (its square overflows double)");
      inputs_.add(q);
      input_names_.push_back(it.key());
      scalar_inputs_.insert(it.key());
    }
  }

  void read_blocks(const Json& blocks) {
    if (!blocks.is_array())
      throw InputError(source_ + ": covariance_blocks: expected an array of blocks");
    for (std::size_t b = 0; b < blocks.size(); ++b) {
      const std::string where = source_ + ": covariance_blocks[" + std::to_string(b) + "]";
      JsonObjectReader r(blocks[b], where);
      JointInput block;
      block.name = r.string("name");
      if (std::find(blocks_.begin(), blocks_.end(), block.name) != blocks_.end())
        throw InputError(r.where("name") + ": a covariance block named '" + block.name +
                         "' is already defined");
      (void)r.string_or("description", "");
      block.component_names = r.strings("components");
      if (block.component_names.empty()) throw InputError(r.where("components") + ": is empty");
      for (std::size_t c = 0; c < block.component_names.size(); ++c)
        define(block.component_names[c], r.where("components") + "[" + std::to_string(c) + "]");
      if (r.has("observations")) {
        const Json& obs = r.raw("observations");
        const std::string at = r.where("observations");
        if (!obs.is_array() || obs.size() != block.component_names.size())
          throw InputError(at + ": expected one array of readings per component (" +
                           std::to_string(block.component_names.size()) + ")");
        std::vector<std::vector<double>> readings;
        for (std::size_t c = 0; c < obs.size(); ++c) {
          Json wrapper{{"readings", obs[c]}};
          JsonObjectReader w(wrapper, at + "[" + std::to_string(c) + "]");
          readings.push_back(w.numbers("readings"));
        }
        r.finish();
        try {
          block = from_joint_observations(block.name, block.component_names, readings);
        } catch (const InputError& e) {
          throw InputError(where + ": " + e.what());
        }
      } else {
        const int n = static_cast<int>(block.component_names.size());
        const std::vector<double> estimates = r.numbers("estimates", n);
        block.estimates = Eigen::Map<const Eigen::VectorXd>(estimates.data(), n);
        block.covariance = r.matrix("covariance", n, n);
        if (r.has("dof") && !r.raw("dof").is_null()) block.dof = r.number("dof");
        block.distribution =
            parse_distribution(r.string_or("distribution", "normal"), r.where("distribution"));
        if (block.distribution != DistributionKind::kNormal &&
            block.distribution != DistributionKind::kStudentT)
          throw InputError(r.where("distribution") +
                           ": a covariance block is normal or student_t (JCGM 101 6.4.8, 6.4.9)");
        r.finish();
      }
      try {
        inputs_.add(block);
      } catch (const InputError& e) {
        throw InputError(where + ": " + e.what());
      }
      for (const std::string& c : block.component_names) {
        input_names_.push_back(c);
        block_of_component_[c] = block.name;
      }
      blocks_.push_back(block.name);
    }
  }

  void read_correlations(const Json& correlations) {
    if (!correlations.is_array())
      throw InputError(source_ + ": correlations: expected an array of {inputs: [a, b], r}");
    for (std::size_t k = 0; k < correlations.size(); ++k) {
      const std::string where = source_ + ": correlations[" + std::to_string(k) + "]";
      JsonObjectReader r(correlations[k], where);
      const std::vector<std::string> pair = r.strings("inputs");
      if (pair.size() != 2) throw InputError(r.where("inputs") + ": expected two input names");
      const double rho = r.number("r");
      r.finish();
      for (const std::string& name : pair)
        if (!scalar_inputs_.count(name))
          throw InputError(r.where("inputs") + ": '" + name + "' is not a scalar input" +
                           (block_of_component_.count(name)
                                ? " (it belongs to covariance block '" + block_of_component_[name] +
                                      "', whose matrix holds its correlations)"
                                : ""));
      try {
        inputs_.set_correlation(pair[0], pair[1], rho);
      } catch (const InputError& e) {
        throw InputError(where + ": " + e.what());
      }
    }
  }

  void read_definitions(const Json& section, const std::string& name, bool are_outputs) {
    if (!section.is_object())
      throw InputError(source_ + ": " + name + ": expected an object {name: {expression: ...}}");
    if (are_outputs && section.empty()) throw InputError(source_ + ": outputs: is empty");
    for (auto it = section.begin(); it != section.end(); ++it) {
      const std::string where = path(name, it.key());
      define(it.key(), where);
      if (!it.value().is_object())
        throw InputError(where + ": expected an object {\"expression\": \"...\"}");
      Json copy = it.value();
      QuantityDefinition d;
      d.name = it.key();
      take_annotations(copy, where, d.name, &d.description);
      JsonObjectReader r(copy, where);
      const std::string text = r.string("expression");
      r.finish();
      d.where = r.where("expression");
      d.expression = Expression::parse(text, d.where);
      if (are_outputs) outputs_.push_back(d);
      definitions_.emplace_back(std::move(d), are_outputs);
    }
  }

  GumOptions read_options(JsonObjectReader r) {
    GumOptions o;
    o.coverage_probability = r.number_or("coverage_probability", o.coverage_probability);
    o.second_order_terms = r.boolean_or("second_order_terms", o.second_order_terms);
    const std::string rounding = r.string_or("dof_rounding", "floor");
    if (rounding != "floor" && rounding != "none")
      throw InputError(r.where("dof_rounding") + ": expected \"floor\" or \"none\", got \"" +
                       rounding + "\"");
    o.dof_rounding = rounding == "floor" ? DofRounding::kFloor : DofRounding::kNone;
    r.finish();
    try {
      o.validate();
    } catch (const InputError& e) {
      throw InputError(r.where() + ": " + e.what());
    }
    return o;
  }

  // Resolves every name, orders the definitions so that each comes after what it uses (a cycle
  // is an error naming it) and assigns the slots.
  std::shared_ptr<const EvaluationPlan> build_plan() {
    std::map<std::string, int> input_slot, definition_index;
    for (std::size_t i = 0; i < input_names_.size(); ++i)
      input_slot[input_names_[i]] = static_cast<int>(i);
    for (std::size_t i = 0; i < definitions_.size(); ++i)
      definition_index[definitions_[i].first.name] = static_cast<int>(i);

    const int n = static_cast<int>(definitions_.size());
    std::vector<std::vector<int>> uses(n);  // definition → definitions it reads
    for (int i = 0; i < n; ++i) {
      const QuantityDefinition& d = definitions_[i].first;
      for (const ExpressionVariable& v : d.expression.variables()) {
        if (input_slot.count(v.name)) continue;
        const auto it = definition_index.find(v.name);
        if (it == definition_index.end()) throw_undefined(d, v);
        uses[i].push_back(it->second);
      }
    }
    // Kahn's algorithm over "j is used by i".
    std::vector<int> pending(n);
    std::vector<std::vector<int>> used_by(n);
    for (int i = 0; i < n; ++i) {
      pending[i] = static_cast<int>(uses[i].size());
      for (int j : uses[i]) used_by[j].push_back(i);
    }
    std::vector<int> ready;
    for (int i = n - 1; i >= 0; --i)
      if (pending[i] == 0) ready.push_back(i);
    while (!ready.empty()) {
      const int i = ready.back();
      ready.pop_back();
      order_.push_back(i);
      for (int k : used_by[i])
        if (--pending[k] == 0) ready.push_back(k);
    }
    if (static_cast<int>(order_.size()) < n) throw_cycle(uses, pending);

    auto plan = std::make_shared<EvaluationPlan>();
    plan->num_inputs = static_cast<int>(input_names_.size());
    plan->num_slots = plan->num_inputs + n;
    std::vector<int> slot_of_definition(n);
    for (int k = 0; k < n; ++k) slot_of_definition[order_[k]] = plan->num_inputs + k;
    for (int i : order_) {
      EvaluationPlan::Step step;
      step.expression = definitions_[i].first.expression;
      step.slot = slot_of_definition[i];
      for (const ExpressionVariable& v : step.expression.variables()) {
        const auto it = input_slot.find(v.name);
        step.slot_of_variable.push_back(
            it != input_slot.end() ? it->second : slot_of_definition[definition_index.at(v.name)]);
      }
      plan->steps.push_back(std::move(step));
    }
    for (const QuantityDefinition& d : outputs_)
      plan->output_slots.push_back(slot_of_definition[definition_index.at(d.name)]);
    return plan;
  }

  [[noreturn]] void throw_undefined(const QuantityDefinition& d,
                                    const ExpressionVariable& v) const {
    std::string best;
    std::size_t best_distance = 3;  // suggest only close names
    for (const auto& [name, where] : defined_at_) {
      const std::size_t dist = edit_distance(v.name, name);
      if (dist < best_distance && dist < std::max(name.size(), v.name.size())) {
        best = name;
        best_distance = dist;
      }
    }
    throw InputError(d.where + ": undefined name '" + v.name + "' at column " +
                     std::to_string(v.column) + " (not an input, intermediate or output" +
                     (best.empty() ? std::string(")") : "; did you mean '" + best + "'?)"));
  }

  // Some definitions are left with unresolved uses: walk from one of them along its uses that
  // are also left; the walk must revisit a definition, and the loop from there is a cycle.
  [[noreturn]] void throw_cycle(const std::vector<std::vector<int>>& uses,
                                const std::vector<int>& pending) const {
    int start = 0;
    while (pending[start] == 0) ++start;
    std::vector<int> walk;
    std::vector<int> seen_at(uses.size(), -1);
    int i = start;
    while (seen_at[i] < 0) {
      seen_at[i] = static_cast<int>(walk.size());
      walk.push_back(i);
      for (int j : uses[i])
        if (pending[j] > 0) {
          i = j;
          break;
        }
    }
    std::string cycle;
    for (std::size_t k = static_cast<std::size_t>(seen_at[i]); k < walk.size(); ++k)
      cycle += definitions_[walk[k]].first.name + " -> ";
    cycle += definitions_[i].first.name;
    throw InputError(definitions_[i].first.where + ": circular definition " + cycle +
                     " (each uses the next)");
  }

  void check_all_used(const EvaluationPlan& plan) const {
    // Walk back from the outputs through the steps (reverse dependency order).
    std::vector<char> used(static_cast<std::size_t>(plan.num_slots), 0);
    for (int s : plan.output_slots) used[s] = 1;
    for (auto step = plan.steps.rbegin(); step != plan.steps.rend(); ++step)
      if (used[step->slot])
        for (int s : step->slot_of_variable) used[s] = 1;
    for (std::size_t k = 0; k < order_.size(); ++k) {
      const QuantityDefinition& d = definitions_[order_[k]].first;
      if (!used[plan.num_inputs + k])
        throw InputError(source_ + ": intermediates." + d.name +
                         ": not used by any output; remove it or check the spelling");
    }
    std::map<std::string, bool> block_used;
    for (int i = 0; i < plan.num_inputs; ++i) {
      const std::string& name = input_names_[i];
      const auto block = block_of_component_.find(name);
      if (block != block_of_component_.end()) {
        block_used[block->second] = block_used[block->second] || used[i];
      } else if (!used[i]) {
        throw InputError(path("inputs", name) +
                         ": not used by any output; remove it or check the spelling of the "
                         "expressions");
      }
    }
    for (std::size_t b = 0; b < blocks_.size(); ++b)
      if (!block_used[blocks_[b]])
        throw InputError(source_ + ": covariance_blocks[" + std::to_string(b) +
                         "]: no component of '" + blocks_[b] + "' is used by any output");
  }

  // Evaluates every definition at the estimates; the first that is not finite is an error
  // naming the operation and its column (Model would only say that an output is NaN).
  void evaluate_at_estimates(const EvaluationPlan& plan) {
    std::vector<double> slots(static_cast<std::size_t>(plan.num_slots));
    const Eigen::VectorXd x = inputs_.estimates(input_names_);
    for (int i = 0; i < plan.num_inputs; ++i) slots[i] = x(i);
    for (std::size_t k = 0; k < plan.steps.size(); ++k) {
      const EvaluationPlan::Step& s = plan.steps[k];
      QuantityDefinition& d = definitions_[order_[k]].first;
      slots[s.slot] = s.expression.evaluate(slots.data(), s.slot_of_variable);
      d.value_at_estimates = slots[s.slot];
      if (std::isfinite(d.value_at_estimates)) continue;
      const auto bad = s.expression.first_non_finite(slots.data(), s.slot_of_variable);
      std::string values;
      for (std::size_t v = 0; v < s.slot_of_variable.size(); ++v)
        values += (v ? ", " : "") + s.expression.variables()[v].name + " = " +
                  number_text(slots[s.slot_of_variable[v]]);
      throw InputError(d.where + ": " + (bad ? bad->description : std::string("not finite")) +
                       " at column " + std::to_string(bad ? bad->column : 1) +
                       ", at the input estimates (" + values + ")");
    }
    for (QuantityDefinition& o : outputs_)
      for (const auto& [d, is_output] : definitions_)
        if (is_output && d.name == o.name) o.value_at_estimates = d.value_at_estimates;
  }

  const Json& json_;
  std::string source_;
  InputSet inputs_;
  std::vector<std::string> input_names_;
  std::set<std::string> scalar_inputs_;
  std::map<std::string, std::string> block_of_component_;
  std::vector<std::string> blocks_;
  std::map<std::string, std::string> units_;
  std::map<std::string, std::string> defined_at_;                 // name → where it is defined
  std::vector<std::pair<QuantityDefinition, bool>> definitions_;  // (definition, is output)
  std::vector<QuantityDefinition> outputs_;
  std::vector<int> order_;  // definitions_ indices in evaluation order
};

}  // namespace

BudgetModel parse_budget_model(const Json& json, const std::string& source) {
  return ModelFileReader(json, source).run();
}

BudgetModel read_budget_model(const std::string& path) {
  const std::string bytes = read_file(path);
  BudgetModel model = parse_budget_model(parse_json(bytes, path), path);
  model.sha256 = sha256_hex(bytes);
  return model;
}

Json to_json(const BudgetModel& model) {
  auto definitions = [&](const std::vector<QuantityDefinition>& list) {
    Json j = Json::object();
    for (const QuantityDefinition& d : list) {
      Json e{{"expression", d.expression.text()}, {"value_at_estimates", d.value_at_estimates}};
      if (const auto u = model.units.find(d.name); u != model.units.end()) e["unit"] = u->second;
      if (!d.description.empty()) e["description"] = d.description;
      j[d.name] = e;
    }
    return j;
  };
  return {{"file", model.source},
          {"sha256", model.sha256},
          {"schema", kBudgetModelSchema},
          {"description", model.description},
          {"input_names", model.input_names},
          {"intermediates", definitions(model.intermediates)},
          {"outputs", definitions(model.outputs)}};
}

}  // namespace tracemet::uncertainty
