#include "uncertainty/expression.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>

#include "core/error.h"

namespace tracemet::uncertainty {

namespace {

using Op = Expression::Op;
using Node = Expression::Node;

struct FunctionInfo {
  const char* name;
  Op op;
  int arity;
};

constexpr FunctionInfo kFunctions[] = {
    {"sqrt", Op::kSqrt, 1}, {"exp", Op::kExp, 1}, {"log", Op::kLog, 1},    {"sin", Op::kSin, 1},
    {"cos", Op::kCos, 1},   {"tan", Op::kTan, 1}, {"asin", Op::kAsin, 1},  {"acos", Op::kAcos, 1},
    {"atan", Op::kAtan, 1}, {"abs", Op::kAbs, 1}, {"atan2", Op::kAtan2, 2}};
constexpr const char* kKnownFunctions =
    "sqrt, exp, log, sin, cos, tan, asin, acos, atan, atan2, abs";
constexpr double kPi = 3.14159265358979323846;

const FunctionInfo* find_function(const std::string& name) {
  for (const FunctionInfo& f : kFunctions)
    if (name == f.name) return &f;
  return nullptr;
}

bool is_name_start(char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_'; }
bool is_digit(char c) { return c >= '0' && c <= '9'; }
bool is_name_char(char c) { return is_name_start(c) || is_digit(c); }
bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

std::string number_text(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

bool is_binary(Op op) {
  return op == Op::kAdd || op == Op::kSubtract || op == Op::kMultiply || op == Op::kDivide ||
         op == Op::kPower || op == Op::kAtan2;
}

// Why an operation on finite operands a (and b) gave a non-finite result.
std::string describe_non_finite(Op op, double a, double b, double exponent) {
  switch (op) {
    case Op::kDivide:
      return b == 0.0 ? "division by zero" : "overflow in a division";
    case Op::kSqrt:
      return "sqrt of a negative number (" + number_text(a) + ")";
    case Op::kLog:
      return a == 0.0 ? "log of zero" : "log of a negative number (" + number_text(a) + ")";
    case Op::kAsin:
      return "asin of a number outside [-1, 1] (" + number_text(a) + ")";
    case Op::kAcos:
      return "acos of a number outside [-1, 1] (" + number_text(a) + ")";
    case Op::kExp:
      return "overflow in exp(" + number_text(a) + ")";
    case Op::kPower:
    case Op::kPowerConstant: {
      const double e = op == Op::kPower ? b : exponent;
      if (a < 0.0 && e != std::floor(e))
        return "a negative number (" + number_text(a) + ") to a non-integer power (" +
               number_text(e) + ")";
      if (a == 0.0 && e < 0.0) return "zero to a negative power (" + number_text(e) + ")";
      return "overflow in a power";
    }
    case Op::kAdd:
    case Op::kSubtract:
    case Op::kMultiply:
      return "overflow";
    default:
      return "a result that is not finite";
  }
}

// --- Evaluation
// -----------------------------------------------------------------------------------

template <typename T>
T apply_unary(Op op, const T& x, double exponent) {
  using std::abs;
  using std::acos;
  using std::asin;
  using std::atan;
  using std::cos;
  using std::exp;
  using std::log;
  using std::pow;
  using std::sin;
  using std::sqrt;
  using std::tan;
  switch (op) {
    case Op::kNegate:
      return T(-x);
    case Op::kPowerConstant:
      return T(pow(x, exponent));
    case Op::kSqrt:
      return T(sqrt(x));
    case Op::kExp:
      return T(exp(x));
    case Op::kLog:
      return T(log(x));
    case Op::kSin:
      return T(sin(x));
    case Op::kCos:
      return T(cos(x));
    case Op::kTan:
      return T(tan(x));
    case Op::kAsin:
      return T(asin(x));
    case Op::kAcos:
      return T(acos(x));
    case Op::kAtan:
      return T(atan(x));
    case Op::kAbs:
      return T(abs(x));
    default:
      return T(std::numeric_limits<double>::quiet_NaN());  // unreachable: parser emits no other
  }
}

template <typename T>
T apply_binary(Op op, const T& a, const T& b) {
  using std::atan2;
  using std::pow;
  switch (op) {
    case Op::kAdd:
      return T(a + b);
    case Op::kSubtract:
      return T(a - b);
    case Op::kMultiply:
      return T(a * b);
    case Op::kDivide:
      return T(a / b);
    case Op::kPower:
      return T(pow(a, b));
    case Op::kAtan2:
      return T(atan2(a, b));
    default:
      return T(std::numeric_limits<double>::quiet_NaN());  // unreachable
  }
}

// One forward pass over the post-order nodes; `value_of(i)` gives variable i. Returns all node
// values (the last one is the expression's).
template <typename T, typename ValueOf>
void evaluate_nodes(const std::vector<Node>& nodes, ValueOf value_of, std::vector<T>& v) {
  v.resize(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const Node& n = nodes[i];
    switch (n.op) {
      case Op::kConstant:
        v[i] = T(n.value);
        break;
      case Op::kVariable:
        v[i] = value_of(n.variable);
        break;
      default:
        v[i] = is_binary(n.op) ? apply_binary(n.op, v[n.lhs], v[n.rhs])
                               : apply_unary(n.op, v[n.lhs], n.value);
    }
  }
}

}  // namespace

bool is_reserved_name(const std::string& name) {
  return name == "pi" || find_function(name) != nullptr;
}

bool is_valid_name(const std::string& name) {
  if (name.empty() || !is_name_start(name[0])) return false;
  for (char c : name)
    if (!is_name_char(c)) return false;
  return true;
}

// --- Parser
// -----------------------------------------------------------------------------------------

// Recursive descent over the grammar of expression.h. Every recursion passes through
// parse_unary(), which bounds the depth.
class ExpressionParser {
 public:
  ExpressionParser(const std::string& text, const std::string& where)
      : text_(text), where_(where) {}

  Expression run() {
    skip_blanks();
    if (at_end()) fail("the expression is empty", 1);
    parse_expression();
    skip_blanks();
    if (!at_end()) {
      if (peek() == ')') fail("unmatched ')'", column());
      fail("unexpected " + quote_here(), column(),
           " (expected an operator or the end of the expression)");
    }
    result_.text_ = text_;
    return std::move(result_);
  }

 private:
  // "<where>: <what> at column <c><hint>": the position right after the problem, the advice
  // after the position.
  [[noreturn]] void fail(const std::string& what, int column, const std::string& hint = "") const {
    throw InputError(where_ + ": " + what + " at column " + std::to_string(column) + hint);
  }

  bool at_end() const { return pos_ >= text_.size(); }
  char peek() const { return at_end() ? '\0' : text_[pos_]; }
  int column() const { return static_cast<int>(pos_) + 1; }
  void skip_blanks() {
    while (!at_end() && is_blank(text_[pos_])) ++pos_;
  }
  // The character at the cursor for a message: 'x', or its byte value when not printable ASCII
  // (a '−' or '×' pasted from a document is the usual cause).
  std::string quote_here() const {
    if (at_end()) return "end of the expression";
    const unsigned char c = static_cast<unsigned char>(peek());
    if (c >= 0x21 && c < 0x7f) return "'" + std::string(1, peek()) + "'";
    char buf[40];
    std::snprintf(buf, sizeof buf, "non-ASCII byte 0x%02x", c);
    return buf;
  }

  int emit(Node node) {
    result_.nodes_.push_back(node);
    return static_cast<int>(result_.nodes_.size()) - 1;
  }
  bool is_constant(int node) const { return result_.nodes_[node].op == Op::kConstant; }
  double constant(int node) const { return result_.nodes_[node].value; }

  // Replaces the constant operands (the last nodes: a constant subtree is one node) by the
  // folded value; a non-finite value is an error now, where its column is known.
  int fold(int count, double value, Op op, double a, double b, double exponent, int col) {
    if (!std::isfinite(value))
      fail("the constant sub-expression gives " + std::string(std::isnan(value) ? "NaN" : "inf") +
               " (" + describe_non_finite(op, a, b, exponent) + ")",
           col);
    result_.nodes_.resize(result_.nodes_.size() - static_cast<std::size_t>(count));
    Node n;
    n.op = Op::kConstant;
    n.value = value;
    n.column = col;
    return emit(n);
  }

  int binary(Op op, int lhs, int rhs, int col) {
    if (is_constant(lhs) && is_constant(rhs)) {
      const double a = constant(lhs), b = constant(rhs);
      return fold(2, apply_binary(op, a, b), op, a, b, 0.0, col);
    }
    if (op == Op::kPower && is_constant(rhs)) {  // x^c: pow(x, c), see expression.h
      const double exponent = constant(rhs);
      result_.nodes_.pop_back();
      return unary(Op::kPowerConstant, lhs, col, exponent);
    }
    Node n;
    n.op = op;
    n.lhs = lhs;
    n.rhs = rhs;
    n.column = col;
    return emit(n);
  }

  int unary(Op op, int operand, int col, double exponent = 0.0) {
    if (is_constant(operand)) {
      const double a = constant(operand);
      return fold(1, apply_unary(op, a, exponent), op, a, 0.0, exponent, col);
    }
    Node n;
    n.op = op;
    n.lhs = operand;
    n.value = exponent;
    n.column = col;
    return emit(n);
  }

  int parse_expression() {
    int lhs = parse_term();
    for (;;) {
      skip_blanks();
      const char c = peek();
      if (c != '+' && c != '-') return lhs;
      const int col = column();
      ++pos_;
      const int rhs = parse_term();
      lhs = binary(c == '+' ? Op::kAdd : Op::kSubtract, lhs, rhs, col);
    }
  }

  int parse_term() {
    int lhs = parse_unary();
    for (;;) {
      skip_blanks();
      const char c = peek();
      if (c != '*' && c != '/') return lhs;
      const int col = column();
      ++pos_;
      if (c == '*' && peek() == '*') fail("'**' is not an operator", col, " (write powers as x^2)");
      const int rhs = parse_unary();
      lhs = binary(c == '*' ? Op::kMultiply : Op::kDivide, lhs, rhs, col);
    }
  }

  int parse_unary() {
    skip_blanks();
    if (++depth_ > kMaxExpressionDepth)
      fail("the expression is nested too deeply (more than " + std::to_string(kMaxExpressionDepth) +
               " levels)",
           column());
    int node;
    const char c = peek();
    if (c == '-' || c == '+') {
      const int col = column();
      ++pos_;
      const int operand = parse_unary();
      node = c == '-' ? unary(Op::kNegate, operand, col) : operand;
    } else {
      node = parse_power();
    }
    --depth_;
    return node;
  }

  int parse_power() {
    const int base = parse_primary();
    skip_blanks();
    if (peek() != '^') return base;
    const int col = column();
    ++pos_;
    const int exponent = parse_unary();  // right-associative, may carry a sign
    return binary(Op::kPower, base, exponent, col);
  }

  int parse_primary() {
    skip_blanks();
    const int col = column();
    const char c = peek();
    if (is_digit(c) || c == '.') return parse_number();
    if (is_name_start(c)) return parse_name();
    if (c == '(') {
      ++pos_;
      const int inner = parse_expression();
      skip_blanks();
      if (peek() != ')')
        fail("expected ')', got " + quote_here(), column(),
             " (to close the '(' at column " + std::to_string(col) + ")");
      ++pos_;
      return inner;
    }
    fail("expected a number, a name or '(', got " + quote_here(), col);
  }

  int parse_number() {
    const std::size_t start = pos_;
    const int col = column();
    while (is_digit(peek())) ++pos_;
    if (peek() == '.') {
      ++pos_;
      while (is_digit(peek())) ++pos_;
    }
    if (pos_ == start + 1 && text_[start] == '.') fail("expected digits around '.'", col);
    if (peek() == 'e' || peek() == 'E') {
      std::size_t p = pos_ + 1;
      if (p < text_.size() && (text_[p] == '+' || text_[p] == '-')) ++p;
      if (p >= text_.size() || !is_digit(text_[p]))
        fail("expected the digits of an exponent after '" + text_.substr(start, pos_ + 1 - start) +
                 "'",
             col);
      pos_ = p;
      while (is_digit(peek())) ++pos_;
    }
    double value = 0.0;
    const char* first = text_.data() + start;
    const char* last = text_.data() + pos_;
    const auto [end, ec] = std::from_chars(first, last, value);
    if (ec == std::errc::result_out_of_range)
      fail("the number '" + std::string(first, last) + "' is out of the range of double", col);
    if (ec != std::errc() || end != last)
      fail("'" + std::string(first, last) + "' is not a number", col);
    Node n;
    n.op = Op::kConstant;
    n.value = value;
    n.column = col;
    return emit(n);
  }

  int parse_name() {
    const std::size_t start = pos_;
    const int col = column();
    while (is_name_char(peek())) ++pos_;
    const std::string name = text_.substr(start, pos_ - start);
    const std::size_t after_name = pos_;
    skip_blanks();
    if (peek() == '(') {
      if (name == "pi") fail("'pi' is a constant, not a function", col);
      const FunctionInfo* f = find_function(name);
      if (!f)
        fail("unknown function '" + name + "'", col,
             std::string(" (known: ") + kKnownFunctions + ")");
      ++pos_;
      std::vector<int> args;
      for (;;) {
        args.push_back(parse_expression());
        skip_blanks();
        if (peek() == ',') {
          ++pos_;
          continue;
        }
        if (peek() == ')') {
          ++pos_;
          break;
        }
        fail("expected ',' or ')' in the arguments of " + name + "(), got " + quote_here(),
             column());
      }
      if (static_cast<int>(args.size()) != f->arity)
        fail(name + "() takes " + std::to_string(f->arity) + " argument" +
                 (f->arity == 1 ? "" : "s") + ", got " + std::to_string(args.size()),
             col);
      return f->arity == 1 ? unary(f->op, args[0], col) : binary(f->op, args[0], args[1], col);
    }
    pos_ = after_name;
    if (name == "pi") {
      Node n;
      n.op = Op::kConstant;
      n.value = kPi;
      n.column = col;
      return emit(n);
    }
    if (find_function(name))
      fail("function '" + name + "' without its argument list", col, " (write " + name + "(...))");
    int index = -1;
    auto& vars = result_.variables_;
    for (std::size_t i = 0; i < vars.size(); ++i)
      if (vars[i].name == name) index = static_cast<int>(i);
    if (index < 0) {
      vars.push_back({name, col});
      index = static_cast<int>(vars.size()) - 1;
    }
    Node n;
    n.op = Op::kVariable;
    n.variable = index;
    n.column = col;
    return emit(n);
  }

  const std::string& text_;
  const std::string& where_;
  std::size_t pos_ = 0;
  int depth_ = 0;
  Expression result_;
};

Expression Expression::parse(const std::string& text, const std::string& where) {
  return ExpressionParser(text, where).run();
}

template <typename T>
T Expression::evaluate(const T* values) const {
  std::vector<T> v;
  evaluate_nodes<T>(
      nodes_, [values](int i) { return values[i]; }, v);
  return v.back();
}

template <typename T>
T Expression::evaluate(const T* slots, const std::vector<int>& slot_of_variable) const {
  std::vector<T> v;
  evaluate_nodes<T>(
      nodes_, [&](int i) { return slots[slot_of_variable[i]]; }, v);
  return v.back();
}

std::optional<NonFiniteOperation> Expression::first_non_finite(
    const double* slots, const std::vector<int>& slot_of_variable) const {
  std::vector<double> v;
  evaluate_nodes<double>(
      nodes_, [&](int i) { return slots[slot_of_variable[i]]; }, v);
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    if (std::isfinite(v[i])) continue;
    const Node& n = nodes_[i];
    if (n.op == Op::kVariable)
      return NonFiniteOperation{n.column, "'" + variables_[n.variable].name + "' is not finite"};
    const double a = v[n.lhs], b = is_binary(n.op) ? v[n.rhs] : 0.0;
    return NonFiniteOperation{n.column, describe_non_finite(n.op, a, b, n.value)};
  }
  return std::nullopt;
}

template double Expression::evaluate<double>(const double*) const;
template Jet1 Expression::evaluate<Jet1>(const Jet1*) const;
template Jet2 Expression::evaluate<Jet2>(const Jet2*) const;
template double Expression::evaluate<double>(const double*, const std::vector<int>&) const;
template Jet1 Expression::evaluate<Jet1>(const Jet1*, const std::vector<int>&) const;
template Jet2 Expression::evaluate<Jet2>(const Jet2*, const std::vector<int>&) const;

}  // namespace tracemet::uncertainty
