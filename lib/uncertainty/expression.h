// Arithmetic expressions over named quantities, for measurement models written in a file
// (tracemet budget, model_file.h). Parsed once into a tree, evaluated many times with
// T = double (values, Monte Carlo), Jet1 (first derivatives) and Jet2 (second derivatives) of
// model.h, so sensitivity coefficients come from automatic differentiation, not differencing.
//
// Grammar (precedence from loosest to tightest; all binary operators left-associative except ^):
//   expression := term (("+" | "-") term)*
//   term       := unary (("*" | "/") unary)*
//   unary      := ("-" | "+") unary | power          -x^2 = -(x^2), as in mathematics
//   power      := primary ("^" unary)?               a^b^c = a^(b^c); x^-1 is allowed
//   primary    := number | name | function "(" expression ("," expression)* ")" | "(" expression
//   ")" number     := digits ["." digits] [("e" | "E") ["+" | "-"] digits]   (also ".5", "2.") name
//   := [A-Za-z_][A-Za-z0-9_]*
// Functions: sqrt exp log (natural) sin cos tan asin acos atan (radians) abs, and atan2(y, x).
// Constant: pi. These names are reserved (is_reserved_name) and cannot name a quantity.
// Blanks (space, tab, newline) separate tokens. Sub-expressions made of numbers only are folded
// into one constant at parse time, so x^2 and x^(1/3) use pow(x, constant), which keeps the
// derivative finite for a negative base with an integer exponent.
//
// Failure modes: parse() throws InputError "<where>: <what> at column <c>" (1-based column of
// the offending character), e.g. "model.json: outputs.l.expression: unknown function 'sqr' at
// column 7 (known: ...)": empty text, unexpected character, missing operand or ")", unknown
// function, wrong number of arguments, a number out of the range of double, a constant
// sub-expression that is not finite (1/0), nesting deeper than kMaxExpressionDepth (so a
// hostile file cannot overflow the stack). Evaluation never throws: a domain error gives NaN or
// inf, which the caller detects; first_non_finite() then names the operation and its column.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "uncertainty/model.h"

namespace tracemet::uncertainty {

// Deepest nesting of parentheses, unary signs, powers and function calls that parse() accepts.
inline constexpr int kMaxExpressionDepth = 200;

// True for the function names and constants of the grammar ("sqrt", ..., "pi").
[[nodiscard]] bool is_reserved_name(const std::string& name);
// True if `name` matches the grammar's name rule (it may still be reserved).
[[nodiscard]] bool is_valid_name(const std::string& name);

struct ExpressionVariable {
  std::string name;
  int column = 0;  // 1-based column of its first occurrence, for error messages
};

// Where and why an evaluation became NaN or inf (see first_non_finite()).
struct NonFiniteOperation {
  int column = 0;           // 1-based column of the operator or function name
  std::string description;  // e.g. "sqrt of a negative number (-0.25)"
};

class Expression {
 public:
  // Parses `text`. `where` prefixes every error message (file and field).
  [[nodiscard]] static Expression parse(const std::string& text, const std::string& where);

  [[nodiscard]] const std::string& text() const { return text_; }
  // The distinct names the expression reads, in order of first occurrence. evaluate() takes
  // their values in this order.
  [[nodiscard]] const std::vector<ExpressionVariable>& variables() const { return variables_; }
  [[nodiscard]] int num_nodes() const { return static_cast<int>(nodes_.size()); }

  // Value with variables()[i] = values[i]. Instantiated for double, Jet1 and Jet2.
  template <typename T>
  [[nodiscard]] T evaluate(const T* values) const;
  // Value with variables()[i] = slots[slot_of_variable[i]]: the caller keeps all quantities of a
  // model in one array and maps each expression's variables into it once.
  template <typename T>
  [[nodiscard]] T evaluate(const T* slots, const std::vector<int>& slot_of_variable) const;

  // Evaluates in double and returns the innermost operation whose operands are finite but whose
  // result is not, or nullopt if the value is finite.
  [[nodiscard]] std::optional<NonFiniteOperation> first_non_finite(
      const double* slots, const std::vector<int>& slot_of_variable) const;

  // Tree node, stored in post-order: the operands of node i are nodes before i, so evaluation is
  // one forward pass without recursion.
  enum class Op : unsigned char {
    kConstant,
    kVariable,
    kAdd,
    kSubtract,
    kMultiply,
    kDivide,
    kPower,
    kPowerConstant,
    kNegate,
    kSqrt,
    kExp,
    kLog,
    kSin,
    kCos,
    kTan,
    kAsin,
    kAcos,
    kAtan,
    kAbs,
    kAtan2
  };
  struct Node {
    Op op = Op::kConstant;
    int lhs = -1, rhs = -1;  // operand node indices (rhs: second operand of binary ops)
    double value = 0.0;      // kConstant: the value; kPowerConstant: the exponent
    int variable = -1;       // kVariable: index into variables()
    int column = 0;          // 1-based column of the token that made the node
  };

 private:
  friend class ExpressionParser;
  std::string text_;
  std::vector<ExpressionVariable> variables_;
  std::vector<Node> nodes_;
};

extern template double Expression::evaluate<double>(const double*) const;
extern template Jet1 Expression::evaluate<Jet1>(const Jet1*) const;
extern template Jet2 Expression::evaluate<Jet2>(const Jet2*) const;
extern template double Expression::evaluate<double>(const double*, const std::vector<int>&) const;
extern template Jet1 Expression::evaluate<Jet1>(const Jet1*, const std::vector<int>&) const;
extern template Jet2 Expression::evaluate<Jet2>(const Jet2*, const std::vector<int>&) const;

}  // namespace tracemet::uncertainty
