#pragma once
// Internal to tsmpc_model: what is checked when a model is built. Each check throws
// std::invalid_argument "KEY: what, with the values"; Model adds the source in front.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "model/model.hpp"
#include "model/program.hpp"

namespace tsmpc::model::checks {

/// Names, sizes, limits and numbers of the description, before anything is compiled.
void validate(const ModelDescription& d);

/// Each premise changes over the states' ranges (a constant one splits nothing).
void premises_vary(const Program& prog, const ModelDescription& d, const CheckOptions& o);

/// C, read off at the unit vectors once the outputs are proven linear in the states, without an
/// offset, at sample points of the states' ranges.
Eigen::MatrixXd output_matrix(const Program& prog, const ModelDescription& d, const CheckOptions& o);

/// Every entry of every vertex model is finite.
void vertices_finite(const std::vector<Vertex>& v);

/// |A(z(x)) x + B(z(x)) u - f(x, u)| <= 1e-9 (1 + |f|) row by row at o.points sample points whose
/// premises are all inside their sectors, u within o's input bounds.
void exactness(const Program& prog, const ModelDescription& d, const CheckOptions& o);

/// Shortest text that reads back as the same double, and a vector as "[a, b, c]".
std::string number(double v);
std::string vector(const Eigen::Ref<const Eigen::VectorXd>& v);

}  // namespace tsmpc::model::checks
