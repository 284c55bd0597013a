// The expressions of a model file: the grammar and every function against <cmath> and values
// computed by hand, the refusals with muParser's position, and evaluation without allocation.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "allocation_counter.hpp"
#include "model/expression.hpp"

using namespace tsmpc::model;

namespace {

// Two states, an input and a parameter, bound to doubles of the fixture.
class Expressions : public ::testing::Test {
 protected:
  double x = 0.3, y = -1.7, u = 2.0, k = 4.0;
  std::vector<Symbol> symbols{{"x", Kind::State, &x}, {"y", Kind::State, &y}, {"u", Kind::Input, &u},
                              {"k", Kind::Parameter, &k}};
  Scope all{symbols, bit(Kind::State) | bit(Kind::Input) | bit(Kind::Parameter), "states, inputs and parameters"};
  Scope states{symbols, bit(Kind::State), "states"};

  double eval(const std::string& text) { return Expression(text, "key", all).value(); }
  std::string refusal(const std::string& text, const Scope& scope) {
    try {
      Expression(text, "dynamics.h3", scope);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "(accepted)";
  }
  std::string refusal(const std::string& text) { return refusal(text, all); }
};

}  // namespace

TEST_F(Expressions, UnaryFunctionsEqualCmath) {
  // Arguments inside every function's domain, the same call on both sides: equal bits.
  for (double a : {-0.9, -0.25, 0.0, 0.1, 0.5, 0.99}) {
    x = a;
    EXPECT_EQ(eval("sin(x)"), std::sin(a));
    EXPECT_EQ(eval("cos(x)"), std::cos(a));
    EXPECT_EQ(eval("tan(x)"), std::tan(a));
    EXPECT_EQ(eval("asin(x)"), std::asin(a));
    EXPECT_EQ(eval("acos(x)"), std::acos(a));
    EXPECT_EQ(eval("atan(x)"), std::atan(a));
    EXPECT_EQ(eval("sinh(x)"), std::sinh(a));
    EXPECT_EQ(eval("cosh(x)"), std::cosh(a));
    EXPECT_EQ(eval("tanh(x)"), std::tanh(a));
    EXPECT_EQ(eval("exp(x)"), std::exp(a));
    EXPECT_EQ(eval("abs(x)"), std::fabs(a));
    EXPECT_EQ(eval("sqrt(abs(x))"), std::sqrt(std::fabs(a)));
    EXPECT_EQ(eval("log(abs(x) + 1)"), std::log(std::fabs(a) + 1.0));
  }
}

TEST_F(Expressions, BinaryFunctionsEqualCmath) {
  for (double a : {-2.5, -0.5, 0.75, 3.0})
    for (double b : {-1.25, 0.5, 2.0}) {
      x = a;
      y = b;
      EXPECT_EQ(eval("atan2(x, y)"), std::atan2(a, b));
      EXPECT_EQ(eval("min(x, y)"), std::fmin(a, b));
      EXPECT_EQ(eval("max(x, y)"), std::fmax(a, b));
      EXPECT_EQ(eval("pow(abs(x), y)"), std::pow(std::fabs(a), b));
    }
}

TEST_F(Expressions, GrammarAgainstHandComputedValues) {
  EXPECT_EQ(eval("2"), 2.0);
  EXPECT_EQ(eval("0.5"), 0.5);
  EXPECT_EQ(eval("1e-3"), 1e-3);
  EXPECT_EQ(eval("pi"), std::numbers::pi);
  EXPECT_EQ(eval("1 + 2*3"), 7.0);
  EXPECT_EQ(eval("(1 + 2)*3"), 9.0);
  EXPECT_EQ(eval("8/4/2"), 1.0);         // left-associative
  EXPECT_EQ(eval("2^3^2"), 512.0);       // ^ right-associative, as in mathematics
  EXPECT_EQ(eval("-2^2"), -4.0);         // unary minus binds less than ^
  EXPECT_EQ(eval("-x"), -0.3);
  EXPECT_EQ(eval("k - -x"), 4.0 - -0.3);
  EXPECT_EQ(eval("u*k + x"), 2.0 * 4.0 + 0.3);
  EXPECT_EQ(eval("k^2"), 16.0);
  EXPECT_EQ(eval("k^0.5"), 2.0);
  EXPECT_DOUBLE_EQ(eval("(k - u)/k*y"), -0.85);  // (4 - 2)/4 * -1.7
}

// States, inputs and premises are read where they are bound, at each evaluation; parameters are
// compiled in with the values they had (a Model recompiles when one changes).
TEST_F(Expressions, BindsTheSlotsOfStatesAndInputsAndCompilesParametersIn) {
  const Expression e("x*k + u", "key", all);
  EXPECT_EQ(e.value(), 0.3 * 4.0 + 2.0);
  x = 1.5;
  k = -2.0;
  EXPECT_EQ(e.value(), 1.5 * 4.0 + 2.0);
  EXPECT_EQ(Expression("x*k + u", "key", all).value(), 1.5 * -2.0 + 2.0) << "compiled again: the new k";
  EXPECT_FALSE(e.constant());
  EXPECT_TRUE(Expression("2*pi + 1", "key", all).constant());
  EXPECT_TRUE(Expression("k/2", "key", all).constant()) << "a parameter alone is a number of the bytecode";
  const Expression alone(" x ", "key", all);
  EXPECT_FALSE(alone.constant());
  x = -7.25;
  EXPECT_EQ(alone.value(), -7.25) << "a name alone reads its slot";
}

TEST_F(Expressions, RefusalsNameTheKeyAndThePosition) {
  // Positions count from 1: the ')' is the 12th character.
  EXPECT_EQ(refusal("-k/u*sin(x)) + 1"), "dynamics.h3: unexpected ')' at position 12");
  EXPECT_EQ(refusal("x + zz"), "dynamics.h3: unknown name 'zz' at position 5");
  EXPECT_EQ(refusal("x + u", states),
            "dynamics.h3: references input 'u' (allowed here: states) at position 5");
  EXPECT_EQ(refusal("sin(x"), "dynamics.h3: missing ')'");
  EXPECT_EQ(refusal("x +"), "dynamics.h3: unexpected end of expression");
  EXPECT_EQ(refusal("x < 1"), "dynamics.h3: unexpected '<' at position 3");
  EXPECT_EQ(refusal("x > 0 ? 1 : 2"), "dynamics.h3: unexpected '>' at position 3");
  EXPECT_EQ(refusal("x, y"), "dynamics.h3: one expression expected, got several separated by ','");
  EXPECT_EQ(refusal("x y"), "dynamics.h3: unexpected 'y' at position 3");
  EXPECT_NE(refusal("atan2(x)").find("dynamics.h3: "), std::string::npos);
}

TEST_F(Expressions, MuParsersOwnExtrasAreNotTheGrammar) {
  for (const char* e : {"ln(x)", "log10(x)", "sum(x, y)", "avg(x, y)", "sign(x)", "rint(x)", "_pi", "_e"})
    EXPECT_EQ(refusal(e).rfind("dynamics.h3: unknown name '", 0), 0u) << e << ": " << refusal(e);
}

TEST(Names, ReservedAndMalformedAreRefused) {
  EXPECT_NO_THROW(check_name("theta_dot", "k"));
  EXPECT_NO_THROW(check_name("_h2", "k"));
  for (const char* bad : {"sin", "pi", "atan2", "pow", "abs"}) {
    try {
      check_name(bad, "states[1].name");
      ADD_FAILURE() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()), "states[1].name: '" + std::string(bad) +
                                           "' is the name of a function or constant of the expressions");
    }
  }
  for (const char* bad : {"", "2x", "a-b", "h 1"}) EXPECT_THROW(check_name(bad, "k"), std::invalid_argument) << bad;
}

TEST_F(Expressions, EvaluationAllocatesNothing) {
  const Expression e("sqrt(abs(x))*k + atan2(y, u)^2 - min(x, y)", "key", all);
  double sum = 0.0;
  tsmpc::test::AllocationCount count;
  for (int i = 0; i < 1000; ++i) {
    x = 0.001 * i;
    sum += e.value();
  }
  EXPECT_EQ(count.stop(), 0);
  EXPECT_TRUE(std::isfinite(sum));
}
