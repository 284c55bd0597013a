#include "conclusions.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/printf.h>

#include "analysis/analysis.hpp"

namespace tsmpc::reproduce {
namespace {

std::string of(int k, int n) { return std::to_string(k) + " of " + std::to_string(n); }
std::string of(Share s) { return of(s.same, s.n); }

// -1: a < b, 0: the same value (analysis::same_value, as the tables), 1: a > b; NaN is neither.
int compare(double a, double b) {
  if (analysis::same_value(a, b)) return 0;
  return a < b ? -1 : 1;
}

std::string range(double lo, double hi) { return lo == hi ? num(lo) : num(lo) + "-" + num(hi); }

std::string outputs(const std::vector<int>& c) {
  std::string s;
  for (int i : c) s += (s.empty() ? "y" : ", y") + std::to_string(i + 1);
  return s;
}

std::string sdi_pair(const Facts& f) { return "SDI " + num(f.sdi_ana) + " % against " + num(f.sdi_pso) + " % for PSO"; }

}  // namespace

std::string fmt(const char* f, double v) { return ::fmt::sprintf(f, v); }

std::string num(double v) { return std::isfinite(v) ? fmt("%.4g", v) : std::string("n/a"); }

Majority majority(Share s) {
  if (s.n <= 0) return Majority::none;
  if (2 * s.same > s.n) return Majority::most;
  if (2 * s.same == s.n) return Majority::half;
  return Majority::few;
}

std::string speed_conclusion(const Facts& f) {
  switch (majority(f.speed)) {
    case Majority::none: return "No speed row could be compared (RT and ST undefined in both runs). ";
    case Majority::most: return "The speed claim is reproduced in most rows (" + of(f.speed) + "). ";
    case Majority::half: return "The speed claim is reproduced in half of the rows (" + of(f.speed) + "). ";
    case Majority::few: break;
  }
  std::string s = "The speed claim is **not** reproduced on our plant (" + of(f.speed) +
                  " rows): PSO minimises the closed-loop ITAE of exactly this scenario, while λ = ½·diag(Φ'Φ) "
                  "penalises every move about as much as half the squared output change it causes. ";
  const int d = compare(f.sdi_ana, f.sdi_pso);
  s += d < 0 ? "The analytical loop is the less damped one (" + sdi_pair(f) + ")"
             : "The analytical loop is not the less damped one (" + sdi_pair(f) + ")";
  s += f.unsettled_ana > 0 ? "; it does not settle within the run on " +
                                 of(f.unsettled_ana, f.channels) + " outputs (ST n/a). "
                           : "; it settles within the run on every output. ";
  return s;
}

std::string energy_conclusion(const Facts& f) {
  const bool ratios = f.energy_ratio_min <= f.energy_ratio_max;  // at least one finite ratio
  const std::string quoted = ratios ? "PSO's VARU, CSE and CEE are " + fmt("%.3g", f.energy_ratio_min) + " to " +
                                          fmt("%.3g", f.energy_ratio_max) + " times the analytical ones"
                                    : std::string("no energy ratio is defined");
  switch (majority(f.energy)) {
    case Majority::none: return "No energy row could be compared. ";
    case Majority::most:
      return "The energy claim **is** reproduced (" + of(f.energy) + " rows): " +
             (ratios && f.energy_ratio_min > 1 ? "the analytical tuning moves the inputs less on every energy row ("
                                                      + quoted + "). "
                                                : quoted + ". ");
    case Majority::half:
      return "The energy claim is reproduced in half of the rows (" + of(f.energy) + "; " + quoted + "). ";
    case Majority::few: break;
  }
  return "The energy claim is not reproduced in most rows (" + of(f.energy) + "; " + quoted + "). ";
}

std::string overshoot_conclusion(const Facts& f) {
  double ana_lo = INFINITY, ana_hi = -INFINITY, pso_lo = INFINITY, pso_hi = -INFINITY;
  int more = 0, less = 0;
  for (int c = 0; c < f.channels; ++c) {
    const double a = f.ov_ana[static_cast<std::size_t>(c)], p = f.ov_pso[static_cast<std::size_t>(c)];
    ana_lo = std::min(ana_lo, a), ana_hi = std::max(ana_hi, a);
    pso_lo = std::min(pso_lo, p), pso_hi = std::max(pso_hi, p);
    if (!std::isfinite(a) || !std::isfinite(p)) continue;
    const int d = compare(a, p);
    more += d > 0;
    less += d < 0;
  }
  std::string s = "Overshoot: the analytical (5, 29) run overshoots " + range(ana_lo, ana_hi) + " % against " +
                  range(pso_lo, pso_hi) + " % for PSO, ";
  if (2 * less > f.channels)
    s += "so the paper's \"less overshoot\" is reproduced here (less on " + of(less, f.channels) + " outputs). ";
  else if (2 * more > f.channels)
    s += "so the paper's \"less overshoot\" is reversed here (more on " + of(more, f.channels) + " outputs). ";
  else
    s += "so the paper's \"less overshoot\" is neither reproduced nor reversed here (less on " +
         of(less, f.channels) + ", more on " + of(more, f.channels) + " outputs). ";
  return s;
}

std::string static_error_conclusion(const Facts& f) {
  if (f.unsettled_ana > 0)
    return "SE (|y_des − y| at the last sample) is larger for a run that has not converged within it; the "
           "analytical (5, 29) run has not settled on " + of(f.unsettled_ana, f.channels) +
           " outputs, so there SE says more about the run length than about the tuning. ";
  return "SE (|y_des − y| at the last sample): the analytical (5, 29) run settles within the run on every output, "
         "so SE compares converged responses. ";
}

std::string sdi_conclusion(const Facts& f) {
  const int d = compare(f.sdi_ana, f.sdi_pso);
  std::string s = "SDI (one value per run, repeated in the three tables): here the analytical tuning has the " +
                  std::string(d < 0 ? "smaller" : d > 0 ? "larger" : "same") + " stability degree (" + sdi_pair(f) +
                  "); in the paper its SDI is ";
  std::vector<int> smaller, equal, larger;
  for (int c = 0; c < static_cast<int>(f.paper_sdi.size()); ++c) {
    const auto& p = f.paper_sdi[static_cast<std::size_t>(c)];
    (p[1] < p[0] ? smaller : p[1] == p[0] ? equal : larger).push_back(c);  // printed digits: exact
  }
  std::string parts;
  if (!smaller.empty()) parts += "smaller on " + outputs(smaller);
  if (!equal.empty()) parts += (parts.empty() ? "" : ", ") + std::string("equal on ") + outputs(equal);
  if (!larger.empty()) parts += (parts.empty() ? "" : ", ") + std::string("larger on ") + outputs(larger);
  s += parts;
  if (!equal.empty() && d != 0) s += " (an SDI row the paper prints equal cannot go its way)";
  return s + ".";
}

std::string lambda_conclusion(const Facts& f) {
  const bool inside = f.lambda_paper_min >= f.lambda_pso_min && f.lambda_paper_max <= f.lambda_pso_max;
  const bool apart = f.lambda_paper_max < f.lambda_pso_min || f.lambda_paper_min > f.lambda_pso_max;
  std::string s = "Its analytical λ (" + range(f.lambda_paper_min, f.lambda_paper_max) + ") lie " +
                  (inside ? "inside" : apart ? "outside" : "partly inside") + " the range PSO finds here (" +
                  range(f.lambda_pso_min, f.lambda_pso_max) + ")";
  if (inside) s += ", i.e. they are values PSO also finds on a plant like ours";
  s += "; ours, at λ " + range(f.lambda_ana_min, f.lambda_ana_max) + ", lie " +
       (f.lambda_ana_min > f.lambda_pso_max   ? "above PSO's whole range"
        : f.lambda_ana_max < f.lambda_pso_min ? "below PSO's whole range"
                                              : "within or across PSO's range");
  const std::string rows = of(f.speed);
  switch (majority(f.speed)) {
    case Majority::few:
      s += ", and our analytical run is the slower one (" + rows + " speed rows go the paper's way)";
      break;
    case Majority::most:
      s += ", and our analytical run is the faster one (" + rows + " speed rows go the paper's way)";
      break;
    case Majority::half:
      s += ", and our analytical run is faster in half of the speed rows (" + rows + ")";
      break;
    case Majority::none: break;
  }
  return s + ".";
}

std::string gamma_conclusion(const Facts& f) {
  const int n = static_cast<int>(f.gamma.size());
  int above = 0;
  double lo = INFINITY, hi = -INFINITY;
  for (double g : f.gamma) {
    above += g > f.gamma_max;
    lo = std::min(lo, g), hi = std::max(hi, g);
  }
  const std::string bound = num(f.gamma_max);
  std::string s;
  if (above == n)
    s = "**The paper's 2-norm stability condition does not hold on our model.** Eq. (15) asks for ||A − B K||₂ ≤ γ ≤ " +
        bound + ". With the embedded integrators of the augmented model the least achievable γ (DSDP, eq. 16) is " +
        fmt("%.4f", lo) + (hi > lo + 1e-9 ? " to " + fmt("%.4f", hi) : std::string()) + " > " + bound +
        " on all " + std::to_string(n) + " regions, so the condition is never satisfied";
  else
    s = "**The paper's 2-norm stability condition holds on " + of(n - above, n) + " regions.** Eq. (15) asks for "
        "||A − B K||₂ ≤ γ ≤ " + bound + "; the least achievable γ (DSDP, eq. 16) is " + fmt("%.4f", lo) +
        (hi > lo + 1e-9 ? " to " + fmt("%.4f", hi) : std::string()) + ", above " + bound + " on " + of(above, n) +
        " regions";
  const std::string example = "OA1: x_target " + num(f.x_target) + ", X_" + std::to_string(f.np_max) + " " +
                              num(f.x_np_max) + "; " + f.np_rule + ": Np " + std::to_string(f.np) + ", ρ " +
                              fmt("%.6f", f.rho);
  if (f.np_identified == 0 && f.np_found == 0)
    s += ", and the paper's element-based identification of Np has no solution on any region; Np comes from the "
         "documented least-ρ fallback (" + example + ").";
  else if (f.np_identified == 0)
    s += ", and the paper's element-based identification of Np has a solution on " + of(f.np_found, n) +
         " regions but a Schur-stable one on none; Np comes from the documented least-ρ fallback (" + example + ").";
  else
    s += "; the paper's element-based identification decides Np on " + of(f.np_identified, n) +
         " regions, the documented least-ρ fallback on the others (" + example + ").";
  return s;
}

std::string overall_conclusion(const Facts& f) {
  std::string s = "What the comparison shows: the analytical tuning is computed in one pass without any closed-loop "
                  "simulation (the timings below); on this plant it ";
  const Majority e = majority(f.energy), v = majority(f.speed);
  s += e == Majority::most ? "uses less control energy (" + of(f.energy) + " energy rows)"
                           : "does not use less control energy in most rows (" + of(f.energy) + " energy rows)";
  const std::string rows = of(f.speed);
  switch (v) {
    case Majority::few:
      s += ", at the price of a slower response (" + rows + " speed rows go the paper's way)";
      break;
    case Majority::most:
      s += ", and is faster too (" + rows + " speed rows)";
      break;
    case Majority::half:
      s += ", and is faster in half of the speed rows (" + rows + ")";
      break;
    case Majority::none:
      s += " (no speed row could be compared)";
      break;
  }
  const int d = compare(f.sdi_ana, f.sdi_pso);
  s += d < 0 ? ", with a smaller stability degree (" + sdi_pair(f) + ")."
             : ", with a stability degree not below PSO's (" + sdi_pair(f) + ").";
  return s;
}

}  // namespace tsmpc::reproduce
