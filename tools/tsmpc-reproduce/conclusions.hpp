#pragma once
// The reproduction report's conclusions: each sentence is chosen by a comparison on the numbers
// it quotes, and quotes them, so that on another vehicle the text follows the numbers. Plain
// functions over small structs (unit-tested in tests/reproduce/test_conclusions.cpp).
#include <array>
#include <string>
#include <vector>

namespace tsmpc::reproduce {

/// 4 significant digits, "n/a" for NaN: what every table prints.
std::string num(double v);
/// printf-style formatting of one number.
std::string fmt(const char* f, double v);

/// Rows of a group (e.g. RT and ST of the three outputs) going the paper's way, of those compared.
struct Share {
  int same = 0, n = 0;
};
enum class Majority { most, half, few, none };  ///< none: no row compared
Majority majority(Share s);

/// Numbers of the main comparison (PSO vs analytical λ at the same horizons) the discussion uses.
struct Facts {
  Share speed, energy;              ///< RT+ST and VARU+CSE+CEE rows going the paper's way
  double energy_ratio_min = 0, energy_ratio_max = 0;  ///< PSO / analytical over VARU, CSE, CEE (finite ones)
  std::array<double, 3> ov_ana{}, ov_pso{};           ///< overshoot per output, %
  int channels = 3;
  int unsettled_ana = 0;            ///< outputs the analytical run did not settle on within the run (ST n/a)
  double sdi_ana = 0, sdi_pso = 0;  ///< the runs' stability degrees, %
  std::array<std::array<double, 2>, 3> paper_sdi{};   ///< the paper's SDI per output {meta, ana}
  double lambda_ana_min = 0, lambda_ana_max = 0;      ///< analytical λ at (5, 29), every region and move
  double lambda_pso_min = 0, lambda_pso_max = 0;      ///< PSO's λ
  double lambda_paper_min = 0, lambda_paper_max = 0;  ///< the paper's analytical λ (Table I)
  std::vector<double> gamma;        ///< least 2-norm bound per region (DSDP, eq. 16)
  double gamma_max = 1;             ///< the paper's bound on γ
  int np_found = 0;                 ///< regions where the element-based identification has a solution
  int np_identified = 0;            ///< regions whose Np it decided (its solution is Schur stable)
  // Region 1's Np step, quoted as the example.
  std::string np_rule;
  int np = 0, np_max = 0;
  double rho = 0, x_target = 0, x_np_max = 0;  ///< x_np_max: X at Np = np_max (NaN if not scanned)
};

/// "The speed claim ...": reproduced or not, with the stability degrees and the unsettled outputs.
std::string speed_conclusion(const Facts& f);
/// "The energy claim ...": reproduced or not, with PSO's energy over the analytical one.
std::string energy_conclusion(const Facts& f);
/// Overshoot: the paper's "less overshoot" reproduced, reversed or mixed, with both ranges.
std::string overshoot_conclusion(const Facts& f);
/// SE: whether the analytical run converged within the run.
std::string static_error_conclusion(const Facts& f);
/// SDI: which tuning has the smaller stability degree, here and in the paper.
std::string sdi_conclusion(const Facts& f);
/// Where the paper's analytical λ lie against ours and PSO's.
std::string lambda_conclusion(const Facts& f);
/// Eq. (15): on how many regions γ exceeds the paper's bound, and what chose Np.
std::string gamma_conclusion(const Facts& f);
/// The closing sentence: what the analytical tuning buys on this plant, and at what price.
std::string overall_conclusion(const Facts& f);

}  // namespace tsmpc::reproduce
