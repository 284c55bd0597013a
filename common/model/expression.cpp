#include "model/expression.hpp"

#include <muParser.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "model/fail.hpp"

namespace tsmpc::model {

namespace {

using Unary = double (*)(double);
using Binary = double (*)(double, double);

struct UnaryFunction {
  const char* name;
  Unary f;
};
struct BinaryFunction {
  const char* name;
  Binary f;
};

// Lambdas, not &std::sqrt: the standard library's functions are not addressable.
const UnaryFunction kUnary[] = {
    {"sqrt", [](double a) { return std::sqrt(a); }},  {"exp", [](double a) { return std::exp(a); }},
    {"log", [](double a) { return std::log(a); }},    {"sin", [](double a) { return std::sin(a); }},
    {"cos", [](double a) { return std::cos(a); }},    {"tan", [](double a) { return std::tan(a); }},
    {"asin", [](double a) { return std::asin(a); }},  {"acos", [](double a) { return std::acos(a); }},
    {"atan", [](double a) { return std::atan(a); }},  {"sinh", [](double a) { return std::sinh(a); }},
    {"cosh", [](double a) { return std::cosh(a); }},  {"tanh", [](double a) { return std::tanh(a); }},
    {"abs", [](double a) { return std::fabs(a); }},
};
const BinaryFunction kBinary[] = {
    {"atan2", [](double a, double b) { return std::atan2(a, b); }},
    {"min", [](double a, double b) { return std::fmin(a, b); }},
    {"max", [](double a, double b) { return std::fmax(a, b); }},
    {"pow", [](double a, double b) { return std::pow(a, b); }},
};
constexpr const char* kPi = "pi";

bool grammar_char(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) || std::isspace(static_cast<unsigned char>(c)) ||
         std::string_view("_.+-*/^(),").find(c) != std::string_view::npos;
}

using detail::fail;

bool name_char(char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; }

bool reserved(const std::string& name) {
  const auto& r = reserved_names();
  return std::find(r.begin(), r.end(), name) != r.end();
}

std::string unknown_name(const std::string& token, const Scope& scope) {
  for (const auto& s : scope.symbols)
    if (s.name == token)
      return std::string("references ") + kind_name(s.kind) + " '" + token + "' (allowed here: " +
             scope.description + ")";
  return "unknown name '" + token + "'";
}

bool in_scope(const std::string& name, const Scope& scope) {
  return std::any_of(scope.symbols.begin(), scope.symbols.end(),
                     [&](const Symbol& s) { return s.name == name && (scope.allowed & bit(s.kind)); });
}

// Characters outside the grammar, and names neither in scope nor reserved, found before muParser
// parses: its own report of an unknown name followed by '(' points at the parenthesis.
void scan(const std::string& text, const std::string& key, const Scope& scope) {
  for (std::size_t i = 0; i < text.size();) {
    const auto at = " at position " + std::to_string(i + 1);
    if (!grammar_char(text[i])) fail(key, "unexpected '" + std::string(1, text[i]) + "'" + at);
    const bool number = std::isdigit(static_cast<unsigned char>(text[i])) || text[i] == '.';
    std::size_t end = i + 1;
    const auto word = [&] {
      while (end < text.size() && name_char(text[end])) ++end;  // a name, or a number's digits
    };
    word();
    if (number && end < text.size() && (text[end] == '+' || text[end] == '-') && std::toupper(text[end - 1]) == 'E') {
      ++end;  // 1e-3: the exponent's sign and digits belong to the number
      word();
    }
    const std::string token = text.substr(i, end - i);
    if (!number && name_char(text[i]) && !in_scope(token, scope) && !reserved(token))
      fail(key, unknown_name(token, scope) + at);
    i = name_char(text[i]) ? end : i + 1;
  }
}

void define_grammar(mu::Parser& p) {
  p.ClearFun();
  p.ClearConst();
  p.ClearPostfixOprt();
  for (const auto& u : kUnary) p.DefineFun(u.name, u.f);
  for (const auto& b : kBinary) p.DefineFun(b.name, b.f);
  p.DefineConst(kPi, std::numbers::pi);
}

// Parameters are constants of the bytecode (their values when compiled): muParser folds what
// they compute alone, such as (Iyy - Izz)/Ixx, once. A new value recompiles (Program).
void bind(mu::Parser& p, const Scope& scope) {
  for (const auto& s : scope.symbols) {
    if (!(scope.allowed & bit(s.kind))) continue;
    if (s.kind == Kind::Parameter)
      p.DefineConst(s.name, *s.slot);
    else
      p.DefineVar(s.name, s.slot);
  }
}

std::string trimmed(const std::string& text) {
  const auto first = text.find_first_not_of(" \t");
  if (first == std::string::npos) return {};
  return text.substr(first, text.find_last_not_of(" \t") - first + 1);
}

// muParser's message, reworded in the model file's terms, with a position counted from 1.
std::string describe(const mu::Parser::exception_type& e, const Scope& scope) {
  const std::string at = " at position " + std::to_string(e.GetPos() + 1);
  switch (e.GetCode()) {
    case mu::ecUNASSIGNABLE_TOKEN: return unknown_name(e.GetToken(), scope) + at;
    case mu::ecUNEXPECTED_EOF: return "unexpected end of expression";
    case mu::ecMISSING_PARENS: return "missing ')'";
    case mu::ecUNEXPECTED_OPERATOR:
    case mu::ecUNEXPECTED_ARG_SEP:
    case mu::ecUNEXPECTED_ARG:
    case mu::ecUNEXPECTED_PARENS:
    case mu::ecUNEXPECTED_VAL:
    case mu::ecUNEXPECTED_VAR:
    case mu::ecUNEXPECTED_FUN:
      if (!e.GetToken().empty()) return "unexpected '" + e.GetToken() + "'" + at;
      break;
    default: break;
  }
  return e.GetMsg();
}

}  // namespace

const char* kind_name(Kind k) {
  switch (k) {
    case Kind::State: return "state";
    case Kind::Input: return "input";
    case Kind::Parameter: return "parameter";
    case Kind::Premise: return "premise";
  }
  return "?";
}

const std::vector<std::string>& reserved_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const auto& u : kUnary) n.emplace_back(u.name);
    for (const auto& b : kBinary) n.emplace_back(b.name);
    n.emplace_back(kPi);
    return n;
  }();
  return names;
}

void check_name(const std::string& name, const std::string& key) {
  const bool starts = !name.empty() && (std::isalpha(static_cast<unsigned char>(name[0])) || name[0] == '_');
  const bool rest = std::all_of(name.begin(), name.end(),
                                [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
  if (!starts || !rest)
    fail(key, "'" + name + "' is not a name (a letter or '_', then letters, digits or '_')");
  if (reserved(name))
    fail(key, "'" + name + "' is the name of a function or constant of the expressions");
}

Expression::Expression(const std::string& text, const std::string& key, const Scope& scope) {
  scan(text, key, scope);
  auto p = std::make_unique<mu::Parser>();
  try {
    define_grammar(*p);
    bind(*p, scope);
    p->SetExpr(text);
    // GetUsedVar re-parses and drops the bytecode, so it comes before the evaluation that
    // compiles the bytecode for good.
    const bool names_nothing = p->GetUsedVar().empty();
    const double first = p->Eval();
    if (p->GetNumResults() != 1) fail(key, "one expression expected, got several separated by ','");
    if (names_nothing) {
      constant_ = first;
      return;
    }
    // A name alone (phi_dot, the derivative of phi): read where it is bound, without the bytecode.
    const std::string name = trimmed(text);
    for (const auto& sym : scope.symbols)
      if (sym.name == name && sym.kind != Kind::Parameter) {
        direct_ = sym.slot;
        return;
      }
  } catch (const mu::Parser::exception_type& e) {
    fail(key, describe(e, scope));
  }
  parser_ = std::move(p);
}

Expression::~Expression() = default;
Expression::Expression(Expression&&) noexcept = default;
Expression& Expression::operator=(Expression&&) noexcept = default;

double Expression::value() const { return direct_ ? *direct_ : parser_ ? parser_->Eval() : constant_; }

}  // namespace tsmpc::model
