// Every refusal at load, each by the key it names: a small valid model (a pendulum, premise
// sin(q)/q) is changed in one place per case and the message is compared with what it must say.
#include <gtest/gtest.h>

#include <string>

#include "model/model_file.hpp"

using namespace tsmpc::model;

namespace {

const std::string kPendulum = R"yaml(name: pendulum
states:
  - {name: q, unit: rad, min: -1, max: 1}
  - {name: w, unit: rad/s, min: -2, max: 2}
inputs: [{name: tau, unit: N m}]
outputs: [{name: angle, unit: rad, expr: "q"}]
parameters: {g: 9.81, l: 0.5, m: 0.2}
dynamics:
  q: "w"
  w: "-g/l*sin(q) + tau/(m*l^2)"
premises:
  - {name: s, expr: "sin(q)/q", min: 0.84, max: 1}
quasi_lpv:
  A: [["0", "1"], ["-g/l*s", "0"]]
  B: [["0"], ["1/(m*l^2)"]]
)yaml";

// kPendulum with its one occurrence of `from` replaced by `to`.
std::string with(const std::string& from, const std::string& to) {
  const auto at = kPendulum.find(from);
  if (at == std::string::npos || kPendulum.find(from, at + 1) != std::string::npos)
    throw std::logic_error("test: '" + from + "' is not in the model exactly once");
  return kPendulum.substr(0, at) + to + kPendulum.substr(at + from.size());
}

std::string refusal(const std::string& text) {
  try {
    parse_model(text, "pendulum.yaml");
  } catch (const ModelError& e) {
    return e.what();
  }
  return "(accepted)";
}

std::string refusal(ModelDescription d) {
  try {
    Model m(std::move(d));
  } catch (const ModelError& e) {
    return e.what();
  }
  return "(accepted)";
}

// The message starts with the source and the key, and holds `rest`.
void expect_refused(const std::string& message, const std::string& key, const std::string& rest = "") {
  EXPECT_EQ(message.rfind("pendulum.yaml: " + key + ": ", 0), 0u) << message;
  EXPECT_NE(message.find(rest), std::string::npos) << message;
}

}  // namespace

TEST(Refusals, TheBaseModelIsAccepted) {
  const Model m = parse_model(kPendulum, "pendulum.yaml");
  EXPECT_EQ(m.nv(), 2);
  EXPECT_EQ(m.vertices()[0].A(1, 0), -9.81 / 0.5 * 0.84);
  EXPECT_EQ(m.vertices()[1].A(1, 0), -9.81 / 0.5 * 1.0);
}

TEST(Refusals, MalformedExpressionNamesKeyAndPosition) {
  EXPECT_EQ(refusal(with("-g/l*sin(q) +", "-g/l*sin(q)) +")), "pendulum.yaml: dynamics.w: unexpected ')' at position 12");
  EXPECT_EQ(refusal(with("sin(q) +", "sin(q) <")), "pendulum.yaml: dynamics.w: unexpected '<' at position 13");
  expect_refused(refusal(with("\"w\"\n", "\"w, q\"\n")), "dynamics.q", "one expression expected");
}

TEST(Refusals, UnknownAndOutOfScopeNames) {
  expect_refused(refusal(with("tau/(m*", "tau/(mass*")), "dynamics.w", "unknown name 'mass' at position 20");
  expect_refused(refusal(with("sin(q) +", "ln(q) +")), "dynamics.w", "unknown name 'ln'");
  expect_refused(refusal(with("\"sin(q)/q\"", "\"sin(q)/q + tau\"")), "premises.s.expr", "references input 'tau'");
  expect_refused(refusal(with("\"sin(q)/q\"", "\"sin(q)/q*s\"")), "premises.s.expr", "references premise 's'");
  expect_refused(refusal(with("\"-g/l*s\"", "\"-g/l*sin(q)/q\"")), "quasi_lpv.A[1][0]",
                 "references state 'q' (allowed here: premises and parameters)");
  expect_refused(refusal(with("\"1/(m*l^2)\"", "\"tau/(m*l^2)\"")), "quasi_lpv.B[1][0]", "references input 'tau'");
  expect_refused(refusal(with("expr: \"q\"", "expr: \"q + tau\"")), "outputs.angle.expr", "references input 'tau'");
}

TEST(Refusals, DuplicateAndReservedNames) {
  expect_refused(refusal(with("m: 0.2}", "m: 0.2, q: 1}")), "parameters[3].name", "'q' is already the name of a state");
  expect_refused(refusal(with("m: 0.2}", "m: 0.2, g: 1}")), "parameters.g", "given twice");
  expect_refused(refusal(with("m: 0.2}", "m: 0.2, exp: 1}")), "parameters[3].name", "name of a function");
  expect_refused(refusal(with("m: 0.2}", "m: 0.2, pi: 3}")), "parameters[3].name", "'pi'");
  expect_refused(refusal(with("{name: s,", "{name: tau,")), "premises[0].name", "already the name of an input");
  expect_refused(refusal(with("{name: tau,", "{name: 2tau,")), "inputs[0].name", "is not a name");
  expect_refused(refusal(with("outputs: [{name: angle, unit: rad, expr: \"q\"}]",
                              "outputs: [{name: a, expr: \"q\"}, {name: a, expr: \"w\"}]")),
                 "outputs[1].name", "already the name of an output");
}

TEST(Refusals, MissingOrExtraDynamics) {
  expect_refused(refusal(with("  q: \"w\"\n", "")), "dynamics.q", "missing");
  expect_refused(refusal(with("  q: \"w\"\n", "  q: \"w\"\n  v: \"0\"\n")), "dynamics.v", "not a state");
  expect_refused(refusal(with("  q: \"w\"\n", "  q: \"w\"\n  q: \"0\"\n")), "dynamics.q", "given twice");
}

TEST(Refusals, PremiseThatDoesNotDependOnTheStates) {
  expect_refused(refusal(with("\"sin(q)/q\"", "\"g/l\"")), "premises.s.expr", "does not depend on the states");
  expect_refused(refusal(with("\"sin(q)/q\"", "\"0*q + 0.9\"")), "premises.s.expr", "does not depend on the states");
}

TEST(Refusals, OutputNotLinearInTheStates) {
  expect_refused(refusal(with("expr: \"q\"", "expr: \"sin(q)\"")), "outputs.angle.expr", "not linear in the states");
  expect_refused(refusal(with("expr: \"q\"", "expr: \"q*w\"")), "outputs.angle.expr", "not linear in the states");
  expect_refused(refusal(with("expr: \"q\"", "expr: \"q + 1\"")), "outputs.angle.expr", "y(0) = 1");
  EXPECT_EQ(parse_model(with("expr: \"q\"", "expr: \"2*q - w/l\""), "pendulum.yaml").C()(0, 1), -2.0);
}

TEST(Refusals, MatrixOfTheWrongSize) {
  expect_refused(refusal(with("[\"-g/l*s\", \"0\"]", "[\"-g/l*s\", \"0\", \"0\"]")), "quasi_lpv.A[1]",
                 "3 entries, expected 2 (one per state)");
  expect_refused(refusal(with("A: [[\"0\", \"1\"], ", "A: [")), "quasi_lpv.A", "1 rows, expected 2");
  expect_refused(refusal(with("B: [[\"0\"], ", "B: [[\"0\", \"0\"], ")), "quasi_lpv.B[0]",
                 "2 entries, expected 1 (one per input)");
}

TEST(Refusals, LimitsOnTheSizes) {
  const ModelDescription base = read_description(kPendulum, "pendulum.yaml");
  ModelDescription d = base;
  while (d.states.size() <= kMaxStates) d.states.push_back({"x" + std::to_string(d.states.size()), "", -1, 1});
  expect_refused(refusal(d), "states", "33 states, expected 1 to 32");
  d = base;
  while (d.inputs.size() <= kMaxInputs) d.inputs.push_back({"u" + std::to_string(d.inputs.size()), ""});
  expect_refused(refusal(d), "inputs", "17 inputs, expected 1 to 16");
  d = base;
  while (d.outputs.size() <= kMaxOutputs) d.outputs.push_back({"y" + std::to_string(d.outputs.size()), "", "q"});
  expect_refused(refusal(d), "outputs", "17 outputs, expected 1 to 16");
  d = base;
  while (d.premises.size() <= kMaxPremises) d.premises.push_back({"z" + std::to_string(d.premises.size()), "q", -1, 1});
  expect_refused(refusal(d), "premises", "7 premises, expected 0 to 6");
  EXPECT_EQ(kMaxVertices, 64);
}

// model::validate checks the description's names, sizes and shapes before anything is compiled,
// with the same messages as the Model it precedes (what a system file's sections are sized by).
TEST(Refusals, ValidateAloneChecksTheDescription) {
  const ModelDescription base = read_description(kPendulum, "pendulum.yaml");
  EXPECT_NO_THROW(validate(base));
  const auto message = [](const ModelDescription& d) {
    try {
      validate(d);
    } catch (const ModelError& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  ModelDescription d = base;
  while (d.states.size() <= kMaxStates) d.states.push_back({"x" + std::to_string(d.states.size()), "", -1, 1});
  expect_refused(message(d), "states", "33 states, expected 1 to 32");
  EXPECT_EQ(message(d), refusal(d));
  d = base;
  while (d.premises.size() <= kMaxPremises) d.premises.push_back({"z" + std::to_string(d.premises.size()), "q", -1, 1});
  expect_refused(message(d), "premises", "7 premises, expected 0 to 6");
  EXPECT_EQ(message(d), refusal(d));
  expect_refused(message(read_description(with("[\"-g/l*s\", \"0\"]", "[\"-g/l*s\", \"0\", \"0\"]"), "pendulum.yaml")),
                 "quasi_lpv.A[1]", "3 entries, expected 2 (one per state)");
}

TEST(Refusals, RangesAndNumbers) {
  expect_refused(refusal(with("name: q, unit: rad, min: -1, max: 1", "name: q, unit: rad, min: 1, max: -1")),
                 "states.q", "min 1 must be < max -1");
  expect_refused(refusal(with("min: 0.84, max: 1", "min: 1, max: 1")), "premises.s", "min 1 must be < max 1");
  expect_refused(refusal(with("g: 9.81", "g: .nan")), "parameters.g", "must be a finite number, got nan");
  expect_refused(refusal(with("min: -2, max: 2", "min: -2, max: .inf")), "states.w.max", "got inf");
  expect_refused(refusal(with("g: 9.81", "g: fast")), "parameters.g", "must be a number, got 'fast'");
}

TEST(Refusals, NotExactNamesRowPointAndBothValues) {
  const std::string m = refusal(with("\"-g/l*s\"", "\"-g/l*s*1.001\""));
  expect_refused(m, "quasi_lpv", "row 1 (dynamics.w) is not exact at x = [");
  EXPECT_NE(m.find("], u = ["), std::string::npos) << m;
  EXPECT_NE(m.find(": A(z(x)) x + B(z(x)) u = "), std::string::npos) << m;
  EXPECT_NE(m.find(", f(x, u) = "), std::string::npos) << m;
}

TEST(Refusals, SectorsThatMissTheStatesRanges) {
  expect_refused(refusal(with("min: 0.84, max: 1", "min: 0.999999, max: 1")), "premises",
                 "points drawn in the states' ranges have every premise inside its [min, max]");
}

TEST(Refusals, ExactnessInputBoundsAreChecked) {
  const Model m = parse_model(kPendulum, "pendulum.yaml");
  CheckOptions o;
  o.u_min = Eigen::VectorXd::Constant(2, -1.0);
  o.u_max = Eigen::VectorXd::Constant(2, 1.0);
  expect_refused([&] {
    try {
      m.check_exactness(o);
    } catch (const ModelError& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  }(), "input bounds: u_min", "2 entries for 1 inputs");
  o.u_min = Eigen::VectorXd::Constant(1, -5.0);
  o.u_max = Eigen::VectorXd::Constant(1, 5.0);
  EXPECT_NO_THROW(m.check_exactness(o));
}

TEST(Refusals, FileShape) {
  expect_refused(refusal(kPendulum + "foo: 1\n"), "foo", "unknown key");
  expect_refused(refusal(with("quasi_lpv:\n", "lpv:\n")), "lpv", "unknown key");
  expect_refused(refusal(with("{name: q, unit: rad,", "{name: q, units: rad,")), "states[0].units", "unknown key");
  expect_refused(refusal(with("name: pendulum\n", "")), "name", "missing");
  EXPECT_EQ(refusal(with("states:\n", "states: [\n")).rfind("pendulum.yaml: line ", 0), 0u);
}
