// The reproduction's robustness section (robustness.hpp): wiring of the campaign library only.
#include "robustness.hpp"

#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "campaign/report.hpp"
#include "campaign/runner.hpp"
#include "campaign/spec.hpp"

namespace tsmpc::reproduce {

namespace fs = std::filesystem;

namespace {

std::string fmt_number(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

// " V" when the base model's outputs share a unit, else "" (the bound is in each output's own).
std::string unit_suffix(const campaign::CampaignSpec& spec) {
  const auto& out = spec.base.model->outputs();
  for (const auto& y : out)
    if (y.unit != out.front().unit) return " (each output's unit)";
  return out.empty() || out.front().unit.empty() ? "" : " " + out.front().unit;
}

}  // namespace

std::string robustness_campaign_model(const fs::path& campaign) {
  return campaign::load_campaign(campaign).base.model->name();
}

RobustnessSection robustness_section(const RobustnessOptions& o) {
  if (o.samples <= 0) throw std::invalid_argument("robustness_section: samples must be > 0");
  const campaign::CampaignSpec spec = campaign::load_campaign(o.campaign);
  for (const char* suffix : {"", "-wal", "-shm", "-journal"}) {
    std::error_code ec;
    fs::remove(fs::path(o.db.string() + suffix), ec);
  }
  campaign::RunOptions ro;
  ro.out = o.db;
  ro.samples = spec.sampling == campaign::Sampling::Lhs ? o.samples : 0;
  ro.jobs = o.jobs;
  ro.progress_interval_s = 2.0;
  if (!o.quiet) {
    ro.log = [](const std::string& m) { std::fprintf(stderr, "tsmpc-reproduce: robustness: %s\n", m.c_str()); };
    ro.progress = [](const campaign::Progress& p) {
      std::fprintf(stderr, "tsmpc-reproduce: robustness: %lld/%lld runs, %lld failed, ETA %.1f s\n",
                   static_cast<long long>(p.done), static_cast<long long>(p.todo), static_cast<long long>(p.failed),
                   p.eta_s);
    };
  }
  const campaign::RunSummary sum = campaign::run_campaign(spec, ro);
  if (!sum.complete) throw std::runtime_error(o.db.string() + ": the robustness campaign did not complete");
  const campaign::CampaignReader reader(o.db);
  const campaign::CampaignReport rep = campaign::analyze_campaign(reader);

  RobustnessSection s;
  s.runs = sum.done;
  s.tunings_s = sum.resolve_s;
  s.runs_s = sum.run_s;
  std::ostringstream md;
  md << (o.paper ? "The paper compares the tunings on the model itself. Here the same tunings meet a plant that is "
                    "not the model: the campaign `"
                  : "The tables above compare the tunings on the model itself. Here tunings by the same methods "
                    "meet a plant that is not the model: the campaign `")
     << o.campaign.generic_string() << "` (" << spec.tunings.size() << " tunings on the same " << rep.runs.size() / std::max<std::size_t>(spec.tunings.size(), 1)
     << " samples, " << campaign::to_string(spec.sampling) << ", seed " << spec.seed << ", base `"
     << spec.base_file.filename().generic_string() << "`; factors:";
  for (const auto& f : spec.factors) {
    md << " `" << f.name << "` ";
    if (f.values.empty()) {
      char b[64];
      std::snprintf(b, sizeof b, "[%.4g, %.4g]", f.lo, f.hi);
      md << b;
    } else {
      md << "{";
      for (std::size_t i = 0; i < f.values.size(); ++i) md << (i ? ", " : "") << f.values[i];
      md << "}";
    }
    md << (&f == &spec.factors.back() ? "" : ",");
  }
  md << "), run in-process (`campaign::run_campaign`) with a small sample count, so the intervals are wide; "
     << (o.paper ? "docs/robustness.md has the full study (`scripts/robustness-study.sh`), its definitions and plots. "
                   "Failures: diverged, "
                 : "docs/robustness.md has the definitions. Failures: diverged (|y_i − y_des,i| beyond " +
                       fmt_number(spec.failure.divergence_rad) + unit_suffix(spec) + " on a true output), ")
     << "a premise outside the T-S sector, a command on a bound longer than "
     << spec.failure.saturation_samples << " samples, or an output not settled at the end. `"
     << rep.primary.name() << "`: max_k max_i |y_i − y_des,i| from " << spec.settle_window_s
     << " s after the last reference change on; median / p95 (nearest rank) / worst over the runs that did not "
        "diverge. \"survived\": the largest tested |scale − 1| up to which no run of the tuning failed (\"≥\": none "
        "failed).\n\n";
  campaign::write_summary_markdown(md, rep);
  s.markdown = md.str();
  return s;
}

}  // namespace tsmpc::reproduce
