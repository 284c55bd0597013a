#include "model/program.hpp"

#include <string>

namespace tsmpc::model {

namespace {

std::vector<Expression> compile(const std::vector<std::string>& texts, const std::vector<std::string>& keys,
                                const Scope& scope) {
  std::vector<Expression> out;
  out.reserve(texts.size());
  for (std::size_t i = 0; i < texts.size(); ++i) out.emplace_back(texts[i], keys[i], scope);
  return out;
}

template <class T, class Text, class Key>
std::vector<Expression> compile(const std::vector<T>& items, Text text, Key key, const Scope& scope) {
  std::vector<std::string> texts, keys;
  for (const auto& item : items) {
    texts.push_back(text(item));
    keys.push_back(key(item));
  }
  return compile(texts, keys, scope);
}

std::vector<Expression> compile_matrix(const std::vector<std::vector<std::string>>& m, const std::string& key,
                                       const Scope& scope) {
  std::vector<std::string> texts, keys;
  for (std::size_t r = 0; r < m.size(); ++r)
    for (std::size_t c = 0; c < m[r].size(); ++c) {
      texts.push_back(m[r][c]);
      keys.push_back(key + "[" + std::to_string(r) + "][" + std::to_string(c) + "]");
    }
  return compile(texts, keys, scope);
}

}  // namespace

Program::Program(const ModelDescription& d, Parts parts) {
  const std::size_t sizes[4] = {d.states.size(), d.inputs.size(), d.parameters.size(), d.premises.size()};
  offset_[1] = static_cast<int>(sizes[0]);
  offset_[2] = offset_[1] + static_cast<int>(sizes[1]);
  offset_[3] = offset_[2] + static_cast<int>(sizes[2]);
  slots_ = std::make_unique<double[]>(offset_[3] + sizes[3]);  // zeroed
  auto add = [this](const std::string& name, Kind k, std::size_t i) {
    symbols_.push_back({name, k, slot(k) + i});
  };
  for (std::size_t i = 0; i < sizes[0]; ++i) add(d.states[i].name, Kind::State, i);
  for (std::size_t i = 0; i < sizes[1]; ++i) add(d.inputs[i].name, Kind::Input, i);
  for (std::size_t i = 0; i < sizes[2]; ++i) add(d.parameters[i].name, Kind::Parameter, i);
  for (std::size_t i = 0; i < sizes[3]; ++i) add(d.premises[i].name, Kind::Premise, i);
  for (std::size_t i = 0; i < sizes[2]; ++i) slot(Kind::Parameter)[i] = d.parameters[i].value;

  const auto P = bit(Kind::Parameter);
  const Scope f{symbols_, bit(Kind::State) | bit(Kind::Input) | P, "states, inputs and parameters"};
  const Scope of_x{symbols_, bit(Kind::State) | P, "states and parameters"};
  const Scope lpv{symbols_, bit(Kind::Premise) | P, "premises and parameters"};
  std::vector<std::string> dynamics_keys;
  for (const auto& s : d.states) dynamics_keys.push_back("dynamics." + s.name);
  dynamics_ = compile(d.dynamics, dynamics_keys, f);
  outputs_ = compile(d.outputs, [](const Output& o) { return o.expr; },
                     [](const Output& o) { return "outputs." + o.name + ".expr"; }, of_x);
  premises_ = compile(d.premises, [](const Premise& p) { return p.expr; },
                      [](const Premise& p) { return "premises." + p.name + ".expr"; }, of_x);
  if (parts == Parts::per_step) return;
  a_ = compile_matrix(d.A, "quasi_lpv.A", lpv);
  b_ = compile_matrix(d.B, "quasi_lpv.B", lpv);
}

void Program::load(Kind k, const Eigen::Ref<const Eigen::VectorXd>& v) const {
  double* s = slot(k);
  for (Eigen::Index i = 0; i < v.size(); ++i) s[i] = v[i];
}

void Program::evaluate(const std::vector<Expression>& e, Eigen::Ref<Eigen::VectorXd> out) {
  for (std::size_t i = 0; i < e.size(); ++i) out[static_cast<Eigen::Index>(i)] = e[i].value();
}

void Program::evaluate(const std::vector<Expression>& e, Eigen::Ref<Eigen::MatrixXd> out) {
  const Eigen::Index cols = out.cols();
  for (std::size_t i = 0; i < e.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    out(k / cols, k % cols) = e[i].value();
  }
}

void Program::rhs(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                  Eigen::Ref<Eigen::VectorXd> dx) const {
  load(Kind::State, x);
  load(Kind::Input, u);
  evaluate(dynamics_, dx);
}

void Program::premises(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> z) const {
  load(Kind::State, x);
  evaluate(premises_, z);
}

void Program::outputs(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) const {
  load(Kind::State, x);
  evaluate(outputs_, y);
}

void Program::state_matrix(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::MatrixXd> A) const {
  load(Kind::Premise, z);
  evaluate(a_, A);
}

void Program::input_matrix(const Eigen::Ref<const Eigen::VectorXd>& z, Eigen::Ref<Eigen::MatrixXd> B) const {
  load(Kind::Premise, z);
  evaluate(b_, B);
}

}  // namespace tsmpc::model
