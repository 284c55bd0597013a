// The run report's and the comparison's plots: data files and scripts for analysis::Gnuplot.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "analysis/analysis.hpp"
#include "analysis/gnuplot.hpp"

namespace tsmpc::analysis {

namespace {

namespace fs = std::filesystem;

std::string short_num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

// Every run-report plot: NaN is missing, a grid, the key outside on the right.
const std::string kPreamble = "set datafile missing 'NaN'\nset grid\nset key outside right top\n";

constexpr std::array<const char*, kChannels> kOut{"phi", "theta", "psi"};
constexpr std::array<const char*, kChannels> kIn{"u1 (tau_phi)", "u2 (tau_theta)", "u3 (tau_psi)"};

// Columns: 1 t | 2-4 y (true) | 5-7 ydes | 8-10 u | 11-14 mu | 15-26 local u (region-major) |
// 27-29 y measured | 30-32 d.
fs::path write_series(const RunSeries& s, const fs::path& file) {
  std::ofstream f(file);
  f << "# t y1 y2 y3 ydes1 ydes2 ydes3 u1 u2 u3 mu1 mu2 mu3 mu4 local(j,i) ymeas1 ymeas2 ymeas3 d1 d2 d3\n";
  for (std::size_t k = 0; k < s.t.size(); ++k) {
    f << gp_num(s.t[k]);
    for (int i = 0; i < kChannels; ++i) f << ' ' << gp_num(s.y[i][k]);
    for (int i = 0; i < kChannels; ++i) f << ' ' << gp_num(s.ydes[i][k]);
    for (int i = 0; i < kChannels; ++i) f << ' ' << gp_num(s.u[i][k]);
    for (int j = 0; j < kRegions; ++j) f << ' ' << gp_num(s.mu[j][k]);
    for (int j = 0; j < kRegions; ++j)
      for (int i = 0; i < kChannels; ++i) f << ' ' << gp_num(s.local[j][i][k]);
    for (int i = 0; i < kChannels; ++i) f << ' ' << gp_num(s.y_meas[i][k]);
    for (int i = 0; i < kChannels; ++i) f << ' ' << gp_num(s.disturbance[i][k]);
    f << '\n';
  }
  if (!f) throw std::runtime_error(file.string() + ": cannot write");
  return file;
}

// True when channel i's measured output is not its true output at some sample.
bool measured_differs(const RunSeries& s, int i) {
  for (std::size_t k = 0; k < s.y[i].size(); ++k)
    if (s.y_meas[i][k] != s.y[i][k] && !(std::isnan(s.y_meas[i][k]) && std::isnan(s.y[i][k]))) return true;
  return false;
}

bool disturbed(const RunSeries& s) {
  for (const auto& d : s.disturbance)
    for (double v : d)
      if (v != 0.0 && !std::isnan(v)) return true;
  return false;
}

std::string layout(const std::string& title) {
  return "set multiplot layout 3,1 title " + gp_quote(title) + "\nset lmargin 12\nset rmargin 22\n";
}

std::string bounds_lines(const RunSeries& s, int i) {
  if (!s.u_min || !s.u_max) return "";
  return ", " + gp_num((*s.u_min)[i]) + " w l dt 3 lw 1.5 lc rgb 'red' t 'u_min', " + gp_num((*s.u_max)[i]) +
         " w l dt 3 lw 1.5 lc rgb 'red' t 'u_max'";
}

std::string yrange_for_bounds(const RunSeries& s, int i) {
  if (!s.u_min || !s.u_max) return "set autoscale y\n";
  const double lo = (*s.u_min)[i], hi = (*s.u_max)[i];
  if (!std::isfinite(lo) || !std::isfinite(hi)) return "set autoscale y\n";
  const double pad = 0.1 * (hi - lo);
  return "set yrange [" + gp_num(lo - pad) + ":" + gp_num(hi + pad) + "]\n";
}

// The gnuplot scripts of plot_report; `data` is the quoted series file (write_series).
std::string outputs_script(const RunSeries& s, const std::string& data, const std::string& id) {  // Fig. 3
  std::ostringstream b;
  b << layout("Outputs (true; measured where it differs) and references, run " + id) << "set xlabel 't [s]'\n";
  for (int i = 0; i < kChannels; ++i) {
    b << "set ylabel " << gp_quote(std::string(kOut[i]) + " [rad]") << "\nplot " << data << " u 1:" << 2 + i
      << " w l lw 2 lc rgb '#0060ad' t " << gp_quote(std::string(kOut[i]) + " true") << ", " << data << " u 1:" << 5 + i
      << " w l dt 2 lw 1.5 lc rgb 'black' t " << gp_quote(std::string(kOut[i]) + "_des");
    if (measured_differs(s, i))  // on top of the true line, small enough to show it
      b << ", " << data << " u 1:" << 27 + i << " w p pt 7 ps 0.5 lc rgb '#e07000' t "
        << gp_quote(std::string(kOut[i]) + " measured");
    b << "\n";
  }
  return b.str();
}

std::string controls_script(const RunSeries& s, const std::string& data, const std::string& id) {  // Fig. 4
  std::ostringstream b;
  b << layout("Control signals and bounds, run " + id) << "set xlabel 't [s]'\n";
  for (int i = 0; i < kChannels; ++i)
    b << yrange_for_bounds(s, i) << "set ylabel " << gp_quote(std::string(kIn[i]) + " [N m]") << "\nplot " << data
      << " u 1:" << 8 + i << " w steps lw 2 t " << gp_quote(std::string("u") + std::to_string(i + 1))
      << bounds_lines(s, i) << "\n";
  return b.str();
}

std::string memberships_script(const std::string& data, const std::string& id) {
  std::ostringstream b;
  b << "set title " << gp_quote("Memberships, run " + id) << "\nset xlabel 't [s]'\nset ylabel 'mu'\nset yrange [-0.05:1.05]\nplot ";
  for (int j = 0; j < kRegions; ++j)
    b << (j ? ", " : "") << data << " u 1:" << 11 + j << " w l lw 2 t " << gp_quote("mu" + std::to_string(j + 1) + " (OA" + std::to_string(j + 1) + ")");
  b << "\n";
  return b.str();
}

std::string local_script(const std::string& data, const std::string& id) {
  std::ostringstream b;
  b << layout("Local versus blended commands, run " + id) << "set xlabel 't [s]'\n";
  for (int i = 0; i < kChannels; ++i) {
    b << "set ylabel " << gp_quote(std::string(kIn[i]) + " [N m]") << "\nplot ";
    for (int j = 0; j < kRegions; ++j)
      b << data << " u 1:" << 15 + 3 * j + i << " w steps lw 1 t " << gp_quote("OA" + std::to_string(j + 1)) << ", ";
    b << data << " u 1:" << 8 + i << " w steps lw 2.5 lc rgb 'black' t 'blended'\n";
  }
  return b.str();
}

// The solve-time histogram, bins computed here (written to `hist`).
std::string solve_times_script(const RunSeries& s, const std::string& id, const fs::path& hist) {
  std::vector<double> all;
  for (const auto& v : s.solve_us) all.insert(all.end(), v.begin(), v.end());
  std::ostringstream b;
  b << "set title " << gp_quote("QP solve times, run " + id) << "\nset xlabel 'solve time [us]'\nset ylabel 'solves'\n";
  if (all.empty()) {
    b << "set label 1 'no solve times recorded' at graph 0.5,0.5 center\nset xrange [0:1]\nset yrange [0:1]\n"
         "plot -1 notitle\n";
    return b.str();
  }
  const int bins = 40;
  const double lo = *std::min_element(all.begin(), all.end());
  double hi = *std::max_element(all.begin(), all.end());
  // Rare outliers (a page fault, a preemption) would squash the histogram: beyond 10x the
  // p99 they are gathered in the last bin and named in a label.
  const double p99 = metrics::summarize(all).p99;
  if (hi > 10 * p99 && p99 > lo) {
    const auto above = std::count_if(all.begin(), all.end(), [&](double v) { return v > p99; });
    b << "set label 2 " << gp_quote(std::to_string(above) + " solves above the p99 " + short_num(p99) + " us (max " + short_num(hi) +
                             " us) are counted in the last bin")
      << " at graph 0.98,0.95 right\n";
    hi = p99;
  }
  if (!(hi > lo)) hi = lo + 1;
  const double w = (hi - lo) / bins;
  std::vector<std::array<long, kRegions>> count(bins, std::array<long, kRegions>{});
  for (int j = 0; j < kRegions; ++j)
    for (double v : s.solve_us[j]) ++count[std::clamp(static_cast<int>((v - lo) / w), 0, bins - 1)][j];
  {
    std::ofstream f(hist);
    for (int k = 0; k < bins; ++k) {
      f << gp_num(lo + (k + 0.5) * w);
      for (int j = 0; j < kRegions; ++j) f << ' ' << count[k][j];
      f << '\n';
    }
  }
  b << "set style fill transparent solid 0.35 noborder\nset boxwidth " << gp_num(w) << " absolute\nplot ";
  for (int j = 0; j < kRegions; ++j)
    b << (j ? ", " : "") << gp_quote(hist.string()) << " u 1:" << 2 + j << " w boxes t " << gp_quote("OA" + std::to_string(j + 1));
  b << "\n";
  return b.str();
}

std::string disturbance_script(const std::string& data, const std::string& id) {  // the torque disturbance per axis
  std::ostringstream b;
  b << layout("Torque disturbance d(t_k), run " + id) << "set xlabel 't [s]'\n";
  for (int i = 0; i < kChannels; ++i)
    b << "set ylabel " << gp_quote("d" + std::to_string(i + 1) + " [N m]") << "\nplot " << data << " u 1:" << 30 + i
      << " w l lw 2 t " << gp_quote("d" + std::to_string(i + 1) + " (" + kOut[i] + " axis)") << "\n";
  return b.str();
}

}  // namespace

std::vector<fs::path> plot_report(const RunReport& r, const fs::path& dir, const PlotOptions& o) {
  fs::create_directories(dir);
  Gnuplot gp(o.gnuplot, o.width, o.height);
  const RunSeries& s = r.series;
  const std::string data = gp_quote(write_series(s, gp.dir() / "series.dat").string());
  const std::string id = r.info.run_id;
  std::vector<fs::path> out;
  const auto plot = [&](const char* file, const std::string& script, const char* what) {
    out.push_back(dir / file);
    gp.run(out.back(), script, what, kPreamble);
  };
  plot("outputs.png", outputs_script(s, data, id), "outputs");
  plot("controls.png", controls_script(s, data, id), "controls");
  plot("memberships.png", memberships_script(data, id), "memberships");
  plot("local_vs_blended.png", local_script(data, id), "local");
  plot("solve_times.png", solve_times_script(s, id, gp.dir() / "hist.dat"), "solve_times");
  if (disturbed(s)) {
    plot("disturbance.png", disturbance_script(data, id), "disturbance");
  } else {
    // An earlier report's plot in the same directory would describe another run.
    std::error_code ec;
    fs::remove(dir / "disturbance.png", ec);
  }
  return out;
}

std::vector<fs::path> plot_compare(const std::vector<RunReport>& reports, const std::vector<std::string>& labels,
                                   const fs::path& dir, const PlotOptions& o) {
  if (reports.empty()) throw std::invalid_argument("plot_compare: no runs");
  fs::create_directories(dir);
  Gnuplot gp(o.gnuplot, o.width, o.height);
  std::vector<std::string> data;
  for (std::size_t k = 0; k < reports.size(); ++k)
    data.push_back(gp_quote(write_series(reports[k].series, gp.dir() / ("run" + std::to_string(k) + ".dat")).string()));
  auto label = [&](std::size_t k) { return k < labels.size() ? labels[k] : reports[k].info.run_id; };
  std::vector<fs::path> out;
  {
    std::ostringstream b;
    b << layout("Outputs of " + std::to_string(reports.size()) + " runs") << "set xlabel 't [s]'\n";
    for (int i = 0; i < kChannels; ++i) {
      b << "set ylabel " << gp_quote(std::string(kOut[i]) + " [rad]") << "\nplot ";
      for (std::size_t k = 0; k < reports.size(); ++k)
        b << data[k] << " u 1:" << 2 + i << " w l lw 2 t " << gp_quote(label(k)) << ", ";
      b << data[0] << " u 1:" << 5 + i << " w l dt 2 lw 1.5 lc rgb 'black' t " << gp_quote(std::string(kOut[i]) + "_des") << "\n";
    }
    out.push_back(dir / "compare_outputs.png");
    gp.run(out.back(), b.str(), "compare_outputs", kPreamble);
  }
  {
    std::ostringstream b;
    b << layout("Control signals of " + std::to_string(reports.size()) + " runs") << "set xlabel 't [s]'\n";
    for (int i = 0; i < kChannels; ++i) {
      b << yrange_for_bounds(reports[0].series, i) << "set ylabel " << gp_quote(std::string(kIn[i]) + " [N m]") << "\nplot ";
      for (std::size_t k = 0; k < reports.size(); ++k)
        b << (k ? ", " : "") << data[k] << " u 1:" << 8 + i << " w steps lw 2 t " << gp_quote(label(k));
      b << bounds_lines(reports[0].series, i) << "\n";
    }
    out.push_back(dir / "compare_controls.png");
    gp.run(out.back(), b.str(), "compare_controls", kPreamble);
  }
  return out;
}

}  // namespace tsmpc::analysis
