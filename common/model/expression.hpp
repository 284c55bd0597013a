#pragma once
// One arithmetic expression of a model file, compiled once at load and evaluated many times.
//
// Why muParser (Debian's libmuparser-dev 2.3.3): it compiles an expression to bytecode once and
// then evaluates that bytecode on variables bound by address, in tens of nanoseconds and without
// allocating, which the plant's right-hand side needs (CVODE calls it many times per sample); it is
// packaged in Debian, so a user writing a model needs no compiler. GiNaC would also differentiate
// symbolically, but it is a computer algebra system: heavier to link, and slow to evaluate unless
// its expressions are compiled to C. Nothing here needs a derivative (C is the gradient of a map
// the checks prove linear, read off at unit vectors).
//
// The grammar is the model file's, not all of muParser's: muParser's own functions and constants
// are cleared and the documented ones defined from <cmath> (2.3.3 has no pow, has min and max only
// as variadic functions, and has others a model file must not come to rely on). Characters outside
// the grammar (comparisons, logic, the ternary) and comma-separated multiple results are refused.
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace mu {
class Parser;
}

namespace tsmpc::model {

/// What a name in an expression stands for.
enum class Kind : unsigned { State, Input, Parameter, Premise };
const char* kind_name(Kind k);  ///< "state", "input", "parameter", "premise"
constexpr unsigned bit(Kind k) { return 1u << static_cast<unsigned>(k); }

/// A name a model defines, bound to the one double the model owns for it.
struct Symbol {
  std::string name;
  Kind kind;
  double* slot;
};

/// The names an expression may use: the symbols whose kind is in `allowed` (a set of bit(Kind)).
/// The other symbols are known, so naming one is refused as "references a state", not "unknown".
struct Scope {
  const std::vector<Symbol>& symbols;
  unsigned allowed;
  const char* description;  ///< e.g. "states, inputs and parameters", for the error message
};

/// The functions an expression may call, and pi: no symbol may take one of these names.
const std::vector<std::string>& reserved_names();

/// Throws std::invalid_argument "KEY: ..." unless `name` is an identifier ([A-Za-z_][A-Za-z0-9_]*)
/// other than a reserved name.
void check_name(const std::string& name, const std::string& key);

class Expression {
 public:
  /// Compiles `text`. Throws std::invalid_argument "KEY: what at position N" (N counted from 1).
  Expression(const std::string& text, const std::string& key, const Scope& scope);
  ~Expression();
  Expression(Expression&&) noexcept;
  Expression& operator=(Expression&&) noexcept;

  /// Evaluates on the current contents of the bound slots. No allocation; not thread-safe (the
  /// bytecode's stack is the parser's).
  double value() const;
  /// True when the expression names no state, input or premise (parameters are constants of the
  /// bytecode); value() is then a stored number.
  bool constant() const { return !parser_ && !direct_; }

 private:
  std::unique_ptr<mu::Parser> parser_;  // null when constant or a name alone
  const double* direct_ = nullptr;      // a name alone: its slot
  double constant_ = 0.0;
};

}  // namespace tsmpc::model
