// The campaign report's plots (report.hpp, plot_campaign): data files and scripts for
// analysis::Gnuplot, the driver the run report uses too.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "analysis/gnuplot.hpp"
#include "campaign/report.hpp"

namespace tsmpc::campaign {

namespace {

namespace fs = std::filesystem;

constexpr const char* kNoData = "set label 1 'no defined value' at graph 0.5,0.5 center\nplot [0:1][0:1] NaN notitle\nunset label 1\n";

bool analysed(const RunRow& r) { return r.status == "ok" && !r.diverged; }

std::vector<const RunRow*> runs_of(const CampaignReport& r, const std::string& tuning) {
  std::vector<const RunRow*> v;
  for (const auto& x : r.runs)
    if (x.tuning == tuning) v.push_back(&x);
  return v;
}

/// Index on its worst channel: the largest finite value over the outputs (RT, ST, OV, SE) or the
/// inputs (VARU, CSE, CEE) (NaN when none).
double worst_channel(const RunRow& r, const std::string& index) {
  if (index == kMaxAbsError) return r.max_abs_error;
  double w = NAN;
  const int n = static_cast<int>(output_index(index) ? r.outputs.size() : r.inputs.size());
  for (int c = 0; c < n; ++c) {
    const double v = index_of(r, {index, c, "", ""});
    if (std::isfinite(v) && !(v <= w)) w = v;
  }
  return w;
}

/// Energies and errors span decades between tunings: a log axis when every value is positive.
std::string y_axis(const std::string& index, double min_value) {
  const bool decades = index == "SE" || index == "VARU" || index == "CSE" || index == "CEE" || index == kMaxAbsError;
  return decades && min_value > 0 && std::isfinite(min_value) ? "set logscale y\nset format y '%g'\n"
                                                               : "unset logscale y\nset format y '% h'\n";
}

/// About four x tics over [lo, hi] at 1, 2 or 5 times a power of ten (the default crowds a 2 x 4 layout).
std::string x_tics(double lo, double hi) {
  const double span = hi - lo;
  if (!(span > 0) || !std::isfinite(span)) return "set xtics autofreq font ',8'\n";
  const double raw = span / 4, p = std::pow(10.0, std::floor(std::log10(raw))), m = raw / p;
  const double step = (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
  return "set xtics " + analysis::gp_num(step) + " font ',8'\n";
}

/// A colour per tuning that stays distinct side by side (Okabe-Ito).
std::string colour(std::size_t k) {
  static const char* c[] = {"#0072B2", "#E69F00", "#009E73", "#CC79A7", "#D55E00", "#56B4E9", "#F0E442", "#000000"};
  return std::string("rgb '") + c[k % 8] + "'";
}

std::string layout(int rows, int cols, const std::string& title) {
  return "set multiplot layout " + std::to_string(rows) + "," + std::to_string(cols) + " title " + analysis::gp_quote(title) + "\n";
}

std::string xtics(const CampaignReport& r) {
  std::string s = "set xtics (";
  for (std::size_t k = 0; k < r.tunings.size(); ++k)
    s += (k ? ", " : "") + analysis::gp_quote(r.tunings[k].name) + " " + std::to_string(k + 1);
  return s + ")\nset xrange [0.5:" + std::to_string(r.tunings.size()) + ".5]\n";
}

// Box plots of one index: one data file per (tuning, channel), finite values of the analysed runs.
std::string box_script(const CampaignReport& r, const std::string& index, const fs::path& tmp) {
  const CampaignModel& m = r.info.model;
  const bool per_channel = index != kMaxAbsError;
  const int channels = per_channel ? static_cast<int>(channels_of(index, m).size()) : 0;
  std::ostringstream b;
  if (per_channel) b << layout(channels, 1, index + " per tuning (runs that did not diverge)");
  b << "set style fill solid 0.3 border -1\nset style boxplot outliers pointtype 7\nset style data boxplot\n"
       "set boxwidth 0.5\nunset key\n"
    << xtics(r);
  for (int c = per_channel ? 0 : -1; c < channels; ++c) {
    const IndexId id = index_id(index, c, m);
    std::ostringstream plot;
    bool any = false;
    double lo = INFINITY;
    for (std::size_t k = 0; k < r.tunings.size(); ++k) {
      const fs::path f = tmp / ("box_" + index + "_" + std::to_string(c + 1) + "_" + std::to_string(k) + ".dat");
      std::ofstream d(f);
      std::size_t n = 0;
      for (const RunRow* x : runs_of(r, r.tunings[k].name)) {
        const double v = index_of(*x, id);
        if (analysed(*x) && std::isfinite(v)) {
          d << analysis::gp_num(v) << "\n";
          lo = std::min(lo, v);
          ++n;
        }
      }
      if (n == 0) continue;
      plot << (any ? ", " : "plot ") << analysis::gp_quote(f.string()) << " using (" << k + 1 << "):1 lc " << colour(k);
      any = true;
    }
    b << "set title " << analysis::gp_quote(id.name() + (id.unit.empty() ? "" : " [" + id.unit + "]")) << "\n" << y_axis(index, lo)
      << (any ? plot.str() + "\n" : std::string(kNoData));
  }
  return b.str();
}

// One panel of the indexes against `factor` (data column col of each tuning's file).
std::string factor_panel(const CampaignReport& r, const std::string& factor, const std::string& panel, std::size_t p,
                         const std::vector<fs::path>& data, const std::vector<std::size_t>& points) {
  const int col = static_cast<int>(p) + 2;
  std::ostringstream b;
  // One key, in the first panel: the others keep their data clear.
  b << "set title " << analysis::gp_quote(panel) << "\n" << (p == 0 ? "set key top left font ',8' opaque\n" : "unset key\n");
  std::ostringstream plot;
  bool any = false;
  for (std::size_t k = 0; k < r.tunings.size(); ++k) {
    if (points[k] == 0) continue;
    const std::string f = analysis::gp_quote(data[k].string());
    plot << (any ? ", " : "plot ") << f << " using 1:($10 == 0 ? $" << col << " : NaN) w p pt 7 ps 0.6 lc " << colour(k)
         << " t " << analysis::gp_quote(r.tunings[k].name) << ", " << f << " using 1:($10 == 1 ? $" << col
         << " : NaN) w p pt 2 ps 1 lc " << colour(k) << " notitle";
    any = true;
  }
  // A panel whose every value is undefined would make gnuplot stop on "all points undefined".
  bool defined = false;
  double lo = INFINITY;
  for (const auto& x : r.runs) {
    const double v = worst_channel(x, panel);
    if (analysed(x) && x.factors.count(factor) && std::isfinite(v)) {
      defined = true;
      lo = std::min(lo, v);
    }
  }
  b << y_axis(panel, lo) << (any && defined ? plot.str() + "\n" : std::string(kNoData));
  return b.str();
}

// Indexes against each factor: 2 x 4 panels, the worst channel of each index, per tuning.
std::string factor_script(const CampaignReport& r, const std::string& factor, const fs::path& tmp) {
  std::vector<fs::path> data(r.tunings.size());
  std::vector<std::size_t> points(r.tunings.size(), 0);
  for (std::size_t k = 0; k < r.tunings.size(); ++k) {
    data[k] = tmp / ("vs_" + file_safe(factor) + "_" + std::to_string(k) + ".dat");
    std::ofstream d(data[k]);
    d << "# factor max_abs_error RT ST OV SE VARU CSE CEE (worst channel) failed\n";
    for (const RunRow* x : runs_of(r, r.tunings[k].name)) {
      const auto it = x->factors.find(factor);
      if (it == x->factors.end() || !analysed(*x)) continue;
      d << analysis::gp_num(it->second) << " " << analysis::gp_num(x->max_abs_error);
      for (const auto& i : kRunIndexes) d << " " << analysis::gp_num(worst_channel(*x, i));
      d << " " << (failed(*x) ? 1 : 0) << "\n";
      ++points[k];
    }
  }
  std::ostringstream b;
  b << layout(2, 4, "Indexes against " + factor + " (worst channel; x: failed run; diverged runs not drawn)")
    << "set xlabel " << analysis::gp_quote(factor) << "\n";
  double lo = INFINITY, hi = -INFINITY;
  for (const auto& x : r.runs)
    if (const auto it = x.factors.find(factor); it != x.factors.end() && std::isfinite(it->second)) {
      lo = std::min(lo, it->second);
      hi = std::max(hi, it->second);
    }
  b << x_tics(lo, hi);
  std::vector<std::string> panels{kMaxAbsError};
  panels.insert(panels.end(), kRunIndexes.begin(), kRunIndexes.end());
  for (std::size_t p = 0; p < panels.size(); ++p) b << factor_panel(r, factor, panels[p], p, data, points);
  return b.str();
}

// "name [unit]" for an axis label.
std::string label(const Channel& c) { return c.unit.empty() ? c.name : c.name + " [" + c.unit + "]"; }

// The worst run's data file: t, y1..ny, ym1..ny, ydes1..ny, u1..nu, d1..nu.
void write_trajectory(const std::vector<TrajectoryRow>& traj, const fs::path& f) {
  std::ofstream d(f);
  d << "# t y1..ny ym1..ny ydes1..ny u1..nu d1..nu\n";
  for (const auto& s : traj) {
    d << analysis::gp_num(s.t);
    for (const auto* a : {&s.y, &s.y_meas, &s.y_des, &s.u, &s.d})
      for (double v : *a) d << " " << analysis::gp_num(v);
    d << "\n";
  }
}

// The worst run of a tuning, from its kept trajectory (written to f): a row per output (left:
// true, measured and reference) and per input (right: command and disturbance).
std::string worst_run_script(const TuningStats& t, const CampaignModel& m, const std::vector<TrajectoryRow>& traj,
                             const fs::path& f) {
  write_trajectory(traj, f);
  const int ny = m.ny(), nu = m.nu();
  const std::string df = analysis::gp_quote(f.string());
  std::ostringstream b;
  b << layout(std::max(ny, nu), 2, "Worst run of " + t.name + ": " + t.worst_run) << "set key outside right top font ',8'\n"
    << "set xlabel 't [s]'\n";
  for (int row = 0; row < std::max(ny, nu); ++row) {
    if (row < ny) {
      const std::string ch = m.outputs[static_cast<std::size_t>(row)].name;
      b << "set ylabel " << analysis::gp_quote(label(m.outputs[static_cast<std::size_t>(row)])) << "\nplot " << df
        << " using 1:" << 2 + ny + row << " w l lw 1 lc rgb 'gray' t " << analysis::gp_quote(ch + " measured") << ", " << df
        << " using 1:" << 2 + row << " w l lw 2 lc 1 t " << analysis::gp_quote(ch + " true") << ", " << df << " using 1:"
        << 2 + 2 * ny + row << " w l dt 2 lw 1.5 lc rgb 'black' t " << analysis::gp_quote(ch + "_des") << "\n";
    } else {
      b << "set multiplot next\n";
    }
    if (row < nu) {
      const Channel& in = m.inputs[static_cast<std::size_t>(row)];
      b << "set ylabel " << analysis::gp_quote(label(in)) << "\nplot " << df << " using 1:" << 2 + 3 * ny + row
        << " w steps lw 2 lc 2 t " << analysis::gp_quote(in.name) << ", " << df << " using 1:" << 2 + 3 * ny + nu + row
        << " w l lw 1 lc 7 t " << analysis::gp_quote("disturbance on " + in.name) << "\n";
    } else {
      b << "set multiplot next\n";
    }
  }
  return b.str();
}

}  // namespace

std::vector<fs::path> plot_campaign(const CampaignReport& r, const CampaignReader* reader, const fs::path& dir,
                                    const CampaignPlotOptions& o) {
  fs::create_directories(dir);
  analysis::Gnuplot gp(o.gnuplot, o.width, o.height);
  const fs::path tmp = gp.dir();
  std::vector<fs::path> out;
  std::vector<std::string> box_indexes = kRunIndexes;
  box_indexes.push_back(kMaxAbsError);
  for (const auto& index : box_indexes) {
    const std::string script = box_script(r, index, tmp);
    out.push_back(dir / ("box_" + index + ".png"));
    gp.run(out.back(), script, "box_" + index);
  }
  for (const auto& factor : r.varied_factors) {
    const std::string script = factor_script(r, factor, tmp);
    out.push_back(dir / ("vs_" + file_safe(factor) + ".png"));
    gp.run(out.back(), script, "vs_" + file_safe(factor));
  }
  if (reader) {  // the worst run of each tuning, when its trajectory was kept
    for (const auto& t : r.tunings) {
      if (t.worst_run.empty()) continue;
      const auto traj = reader->trajectory(t.worst_run);
      if (traj.empty()) continue;
      const std::string script = worst_run_script(t, r.info.model, traj, tmp / ("traj_" + file_safe(t.name) + ".dat"));
      out.push_back(dir / ("worst_" + file_safe(t.name) + ".png"));
      gp.run(out.back(), script, "worst_" + file_safe(t.name));
    }
  }
  return out;
}

}  // namespace tsmpc::campaign
