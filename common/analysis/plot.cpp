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

// The series file's columns (1-based, gnuplot's), from the run's sizes: t | y (ny) | ydes (ny) |
// u (nu) | mu (V) | local u (region-major, V nu) | y measured (ny) | d (nu).
struct Columns {
  explicit Columns(const RunSeries& s)
      : ny(static_cast<int>(s.outputs.size())), nu(static_cast<int>(s.inputs.size())), nv(static_cast<int>(s.mu.size())) {}
  int ny, nu, nv;
  int y(int i) const { return 2 + i; }
  int ydes(int i) const { return 2 + ny + i; }
  int u(int i) const { return 2 + 2 * ny + i; }
  int mu(int j) const { return 2 + 2 * ny + nu + j; }
  int local(int j, int i) const { return 2 + 2 * ny + nu + nv + nu * j + i; }
  int y_meas(int i) const { return 2 + 2 * ny + nu + nv + nu * nv + i; }
  int d(int i) const { return 2 + 3 * ny + nu + nv + nu * nv + i; }
};

// Output i's name, its label with the unit ("phi [rad]"); input i's ("u1 (tau_phi) [N m]").
std::string out_name(const RunSeries& s, int i) { return s.outputs[static_cast<std::size_t>(i)].name; }
std::string with_unit(const std::string& label, const std::string& unit) {
  return unit.empty() ? label : label + " [" + unit + "]";
}
std::string out_label(const RunSeries& s, int i) {
  return with_unit(out_name(s, i), s.outputs[static_cast<std::size_t>(i)].unit);
}
std::string in_label(const RunSeries& s, int i) {
  const auto& in = s.inputs[static_cast<std::size_t>(i)];
  return with_unit("u" + std::to_string(i + 1) + " (" + in.name + ")", in.unit);
}

fs::path write_series(const RunSeries& s, const fs::path& file) {
  const Columns c(s);
  std::ofstream f(file);
  const auto names = [&](const char* prefix, int n) {
    for (int i = 1; i <= n; ++i) f << ' ' << prefix << i;
  };
  f << "# t";
  names("y", c.ny);
  names("ydes", c.ny);
  names("u", c.nu);
  names("mu", c.nv);
  f << " local(j,i)";
  names("ymeas", c.ny);
  names("d", c.nu);
  f << '\n';
  for (std::size_t k = 0; k < s.t.size(); ++k) {
    f << gp_num(s.t[k]);
    for (const auto& v : s.y) f << ' ' << gp_num(v[k]);
    for (const auto& v : s.ydes) f << ' ' << gp_num(v[k]);
    for (const auto& v : s.u) f << ' ' << gp_num(v[k]);
    for (const auto& v : s.mu) f << ' ' << gp_num(v[k]);
    for (const auto& region : s.local)
      for (const auto& v : region) f << ' ' << gp_num(v[k]);
    for (const auto& v : s.y_meas) f << ' ' << gp_num(v[k]);
    for (const auto& v : s.disturbance) f << ' ' << gp_num(v[k]);
    f << '\n';
  }
  if (!f) throw std::runtime_error(file.string() + ": cannot write");
  return file;
}

// True when channel i's measured output is not its true output at some sample.
bool measured_differs(const RunSeries& s, int c) {
  const auto i = static_cast<std::size_t>(c);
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

// One panel per output or input, stacked.
std::string layout(int panels, const std::string& title) {
  return "set multiplot layout " + std::to_string(panels) + ",1 title " + gp_quote(title) +
         "\nset lmargin 12\nset rmargin 22\n";
}

std::string bounds_lines(const RunSeries& s, int i) {
  if (!s.u_min || !s.u_max) return "";
  const auto k = static_cast<std::size_t>(i);
  return ", " + gp_num((*s.u_min)[k]) + " w l dt 3 lw 1.5 lc rgb 'red' t 'u_min', " + gp_num((*s.u_max)[k]) +
         " w l dt 3 lw 1.5 lc rgb 'red' t 'u_max'";
}

std::string yrange_for_bounds(const RunSeries& s, int i) {
  if (!s.u_min || !s.u_max) return "set autoscale y\n";
  const double lo = (*s.u_min)[static_cast<std::size_t>(i)], hi = (*s.u_max)[static_cast<std::size_t>(i)];
  if (!std::isfinite(lo) || !std::isfinite(hi)) return "set autoscale y\n";
  const double pad = 0.1 * (hi - lo);
  return "set yrange [" + gp_num(lo - pad) + ":" + gp_num(hi + pad) + "]\n";
}

// The gnuplot scripts of plot_report; `data` is the quoted series file (write_series).
std::string outputs_script(const RunSeries& s, const std::string& data, const std::string& id) {  // Fig. 3
  const Columns c(s);
  std::ostringstream b;
  b << layout(c.ny, "Outputs (true; measured where it differs) and references, run " + id) << "set xlabel 't [s]'\n";
  for (int i = 0; i < c.ny; ++i) {
    b << "set ylabel " << gp_quote(out_label(s, i)) << "\nplot " << data << " u 1:" << c.y(i)
      << " w l lw 2 lc rgb '#0060ad' t " << gp_quote(out_name(s, i) + " true") << ", " << data << " u 1:" << c.ydes(i)
      << " w l dt 2 lw 1.5 lc rgb 'black' t " << gp_quote(out_name(s, i) + "_des");
    if (measured_differs(s, i))  // on top of the true line, small enough to show it
      b << ", " << data << " u 1:" << c.y_meas(i) << " w p pt 7 ps 0.5 lc rgb '#e07000' t "
        << gp_quote(out_name(s, i) + " measured");
    b << "\n";
  }
  return b.str();
}

std::string controls_script(const RunSeries& s, const std::string& data, const std::string& id) {  // Fig. 4
  const Columns c(s);
  std::ostringstream b;
  b << layout(c.nu, "Control signals and bounds, run " + id) << "set xlabel 't [s]'\n";
  for (int i = 0; i < c.nu; ++i)
    b << yrange_for_bounds(s, i) << "set ylabel " << gp_quote(in_label(s, i)) << "\nplot " << data
      << " u 1:" << c.u(i) << " w steps lw 2 t " << gp_quote(std::string("u") + std::to_string(i + 1))
      << bounds_lines(s, i) << "\n";
  return b.str();
}

std::string memberships_script(const RunSeries& s, const std::string& data, const std::string& id) {
  const Columns c(s);
  std::ostringstream b;
  b << "set title " << gp_quote("Memberships, run " + id) << "\nset xlabel 't [s]'\nset ylabel 'mu'\nset yrange [-0.05:1.05]\nplot ";
  for (int j = 0; j < c.nv; ++j)
    b << (j ? ", " : "") << data << " u 1:" << c.mu(j) << " w l lw 2 t "
      << gp_quote("mu" + std::to_string(j + 1) + " (OA" + std::to_string(j + 1) + ")");
  b << "\n";
  return b.str();
}

std::string local_script(const RunSeries& s, const std::string& data, const std::string& id) {
  const Columns c(s);
  std::ostringstream b;
  b << layout(c.nu, "Local versus blended commands, run " + id) << "set xlabel 't [s]'\n";
  for (int i = 0; i < c.nu; ++i) {
    b << "set ylabel " << gp_quote(in_label(s, i)) << "\nplot ";
    for (int j = 0; j < c.nv; ++j)
      b << data << " u 1:" << c.local(j, i) << " w steps lw 1 t " << gp_quote("OA" + std::to_string(j + 1)) << ", ";
    b << data << " u 1:" << c.u(i) << " w steps lw 2.5 lc rgb 'black' t 'blended'\n";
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
  const std::size_t nv = s.solve_us.size();
  std::vector<std::vector<long>> count(bins, std::vector<long>(nv));
  for (std::size_t j = 0; j < nv; ++j)
    for (double v : s.solve_us[j]) ++count[static_cast<std::size_t>(std::clamp(static_cast<int>((v - lo) / w), 0, bins - 1))][j];
  {
    std::ofstream f(hist);
    for (int k = 0; k < bins; ++k) {
      f << gp_num(lo + (k + 0.5) * w);
      for (const long n : count[static_cast<std::size_t>(k)]) f << ' ' << n;
      f << '\n';
    }
  }
  b << "set style fill transparent solid 0.35 noborder\nset boxwidth " << gp_num(w) << " absolute\nplot ";
  for (std::size_t j = 0; j < nv; ++j)
    b << (j ? ", " : "") << gp_quote(hist.string()) << " u 1:" << 2 + j << " w boxes t " << gp_quote("OA" + std::to_string(j + 1));
  b << "\n";
  return b.str();
}

// The disturbance per input; d_i acts on the axis of output i when the model has one.
std::string disturbance_script(const RunSeries& s, const std::string& data, const std::string& id) {
  const Columns c(s);
  std::ostringstream b;
  b << layout(c.nu, "Torque disturbance d(t_k), run " + id) << "set xlabel 't [s]'\n";
  for (int i = 0; i < c.nu; ++i) {
    const std::string d = "d" + std::to_string(i + 1);
    b << "set ylabel " << gp_quote(with_unit(d, s.inputs[static_cast<std::size_t>(i)].unit)) << "\nplot " << data
      << " u 1:" << c.d(i) << " w l lw 2 t "
      << gp_quote(d + " (" + (i < c.ny ? out_name(s, i) + " axis" : s.inputs[static_cast<std::size_t>(i)].name) + ")")
      << "\n";
  }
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
  plot("memberships.png", memberships_script(s, data, id), "memberships");
  plot("local_vs_blended.png", local_script(s, data, id), "local");
  plot("solve_times.png", solve_times_script(s, id, gp.dir() / "hist.dat"), "solve_times");
  if (disturbed(s)) {
    plot("disturbance.png", disturbance_script(s, data, id), "disturbance");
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
  // On the first run's outputs and inputs; a run without output or input i is left out of its panel.
  const RunSeries& s0 = reports[0].series;
  const Columns c0(s0);
  {
    std::ostringstream b;
    b << layout(c0.ny, "Outputs of " + std::to_string(reports.size()) + " runs") << "set xlabel 't [s]'\n";
    for (int i = 0; i < c0.ny; ++i) {
      b << "set ylabel " << gp_quote(out_label(s0, i)) << "\nplot ";
      for (std::size_t k = 0; k < reports.size(); ++k)
        if (const Columns c(reports[k].series); i < c.ny)
          b << data[k] << " u 1:" << c.y(i) << " w l lw 2 t " << gp_quote(label(k)) << ", ";
      b << data[0] << " u 1:" << c0.ydes(i) << " w l dt 2 lw 1.5 lc rgb 'black' t " << gp_quote(out_name(s0, i) + "_des")
        << "\n";
    }
    out.push_back(dir / "compare_outputs.png");
    gp.run(out.back(), b.str(), "compare_outputs", kPreamble);
  }
  {
    std::ostringstream b;
    b << layout(c0.nu, "Control signals of " + std::to_string(reports.size()) + " runs") << "set xlabel 't [s]'\n";
    for (int i = 0; i < c0.nu; ++i) {
      b << yrange_for_bounds(s0, i) << "set ylabel " << gp_quote(in_label(s0, i)) << "\nplot ";
      for (std::size_t k = 0; k < reports.size(); ++k)
        if (const Columns c(reports[k].series); i < c.nu)
          b << (k ? ", " : "") << data[k] << " u 1:" << c.u(i) << " w steps lw 2 t " << gp_quote(label(k));
      b << bounds_lines(s0, i) << "\n";
    }
    out.push_back(dir / "compare_controls.png");
    gp.run(out.back(), b.str(), "compare_controls", kPreamble);
  }
  return out;
}

}  // namespace tsmpc::analysis
