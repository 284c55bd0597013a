// The pieces both reports of tsmpc-reproduce print (pipeline.hpp).
#include "pipeline.hpp"

#include <algorithm>
#include <stdexcept>

#include "conclusions.hpp"
#include "proc/files.hpp"

namespace tsmpc::reproduce::pipeline {

namespace fs = std::filesystem;

std::string link(const fs::path& target, const fs::path& from_dir) {
  std::error_code ec;
  const fs::path rel = fs::relative(fs::absolute(target), fs::absolute(from_dir), ec);
  return (ec || rel.empty() ? fs::absolute(target) : rel).generic_string();
}

std::string horizons_of(const control::TuningSet& t) {
  bool same = true;
  for (const auto& r : t.regions) same = same && r.nc == t.regions[0].nc && r.np == t.regions[0].np;
  if (same) return "Nc " + std::to_string(t.regions[0].nc) + ", Np " + std::to_string(t.regions[0].np);
  std::string s;
  for (const auto& r : t.regions)
    s += (s.empty() ? "" : "; ") + ("OA" + std::to_string(r.region) + " " + std::to_string(r.nc) + "/" + std::to_string(r.np));
  return s;
}

std::string horizon_ranges(const control::TuningSet& t) {
  int nc_lo = t.regions[0].nc, nc_hi = nc_lo, np_lo = t.regions[0].np, np_hi = np_lo;
  for (const auto& r : t.regions) {
    nc_lo = std::min(nc_lo, r.nc);
    nc_hi = std::max(nc_hi, r.nc);
    np_lo = std::min(np_lo, r.np);
    np_hi = std::max(np_hi, r.np);
  }
  const auto range = [](int lo, int hi) { return std::to_string(lo) + (lo == hi ? "" : "-" + std::to_string(hi)); };
  return "Nc " + range(nc_lo, nc_hi) + ", Np " + range(np_lo, np_hi);
}

std::string lambda_of_move(const Eigen::VectorXd& lambda, int inputs, int move) {
  std::string s;
  for (int i = 0; i < inputs; ++i) s += (i ? ", " : "") + num(lambda[inputs * move + i]);
  return s;
}

std::string join_values(const Eigen::VectorXd& v) {
  std::string s;
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v[i]);
  return s;
}

// The most conservative condition that held and its decay rate, or the growth of the
// counterexample, or "not certified (the conditions are only sufficient)".
std::string certificate_cell(const tuning::CertifyResult& c) {
  if (c.certified) {
    const auto& h = c.conditions[static_cast<std::size_t>(c.held)];
    // One solve: held at a = 1, the decay rate not bisected (--no-certificate-bisect).
    const std::string rate = h.solves > 1 ? "decay rate " + fmt("%.4f", h.alpha) : std::string("V(k+1) < V(k)");
    return std::string("certified: ") + tuning::to_string(h.condition) + ", " + rate + ", cond(P) " + fmt("%.3g", h.cond_p);
  }
  if (c.counterexample.found)
    return "**not certified**: grows by " + fmt("%.4f", c.counterexample.growth_rate) +
           " per sample along a membership period of " + std::to_string(c.counterexample.period.size());
  return c.verdict;
}

std::string fixed_horizons(const Inputs& in) {
  return "(" + std::to_string(in.pso->settings.nc) + ", " + std::to_string(in.pso->settings.np) + ")";
}

void write_cost_rows(std::ostream& md, const Inputs& in) {
  for (const auto& e : *in.exps) {
    double cse = 0;
    for (double v : e.cost.cse) cse += v;
    md << "| " << e.label << " | " << num(e.cost.total) << " |";
    for (std::size_t i = 0; i < e.cost.itae.size(); ++i) md << (i ? ", " : " ") << num(e.cost.itae[i]);
    md << " | " << num(cse) << " | " << e.cost.qp_failures << " | " << num(e.report.sdi) << " % |\n";
  }
}

void write_robustness(std::ostream& md, const Inputs& in, const std::string& heading, const std::string& skipped_note) {
  md << heading << "\n\n";
  if (in.robustness)
    md << in.robustness->markdown << "\n";
  else
    md << "Skipped (`--robustness-samples 0`)" << skipped_note << ".\n\n";
}

void write_volatile(std::ostream& md, const Inputs& in, const fs::path& doc_dir) {
  const Options& o = *in.o;
  const std::string fixed = fixed_horizons(in);
  const int nv = in.cfg->model->nv();
  md << kVolatileHeading << " (differ between runs)\n\n"
     << "| tuning method | wall time | what |\n|---|---|---|\n"
     << "| analytical (own Nc, Np; `tune_analytical`, " << nv << " regions) | " << fmt("%.2f", 1e3 * in.ana_wall_s)
     << " ms | erank, DSDP LMI, ρ scan over Np, λ |\n"
     << "| analytical λ at " << fixed << " | " << fmt("%.3f", 1e3 * in.fixed_wall_s) << " ms | λ step only |\n"
     << "| PSO (population " << o.pso_population << ", " << o.pso_iterations << " iterations, " << in.pso->threads
     << " threads) | " << fmt("%.2f", in.pso_wall_s) << " s | " << in.pso->simulations << " closed-loop simulations |\n\n"
     << "Ratio PSO / analytical (own): **" << fmt("%.3g", in.pso_wall_s / std::max(in.ana_wall_s, 1e-9))
     << " x**; PSO / analytical λ at " << fixed << ": " << fmt("%.3g", in.pso_wall_s / std::max(in.fixed_wall_s, 1e-9))
     << " x. Wall times on a shared machine; see docs/tuning.md sec. 3 for repeated measurements.\n\n";
  if (in.robustness)
    md << "Robustness campaign: " << in.robustness->runs << " closed loops in " << fmt("%.2f", in.robustness->runs_s)
       << " s, its tunings (PSO included) resolved in " << fmt("%.2f", in.robustness->tunings_s) << " s.\n\n";
  md << "| run | run id | database | launch log | wall | QP not solved (OA1-" << nv << ") | solve µs median / p99 (OA1) | "
        "degraded steps | deadline misses |\n|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& e : *in.exps) {
    md << "| " << e.label << " | " << e.run_id << " | [" << e.db.filename().string() << "](" << link(e.db, doc_dir)
       << ") | [" << e.log.filename().string() << "](" << link(e.log, doc_dir) << ") | " << fmt("%.1f", e.run_wall_s)
       << " s |";
    for (const auto& r : e.report.regions) md << " " << r.not_solved;
    md << " | " << num(e.report.regions[0].solve_us.median) << " / " << num(e.report.regions[0].solve_us.p99) << " | "
       << e.report.degraded_steps << " | " << e.report.deadline_misses << " |\n";
  }
  md << "\n";
  for (const auto& e : *in.exps)
    for (const auto& w : e.report.warnings) md << "- warning, " << e.label << ": " << w << "\n";
  md << "\n";
}

void write_doc(const Options& o, const std::string& text) {
  fs::create_directories(o.out_doc.has_parent_path() ? o.out_doc.parent_path() : fs::path("."));
  try {
    tsmpc::proc::write_file_replacing(o.out_doc, text);
  } catch (const std::runtime_error& e) {
    throw Failure(e.what());
  }
}

}  // namespace tsmpc::reproduce::pipeline
