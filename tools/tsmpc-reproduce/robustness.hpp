#pragma once
// tsmpc-reproduce's robustness section: a campaign of the report's model (for the paper's,
// deploy/campaigns/robustness.yaml) run in-process with a small sample count through the
// campaign library (campaign::run_campaign), analysed by campaign::analyze_campaign, and its
// per-tuning table (campaign::write_summary_markdown). docs/robustness.md has the full study.
#include <cstdint>
#include <filesystem>
#include <string>

namespace tsmpc::reproduce {

struct RobustnessOptions {
  std::filesystem::path campaign;  ///< the campaign file
  std::int64_t samples = 0;        ///< samples per tuning (> 0)
  int jobs = 0;                    ///< worker threads, 0 = all cores (no effect on the numbers)
  std::filesystem::path db;        ///< the campaign database to write (replaced)
  bool quiet = false;              ///< no progress lines
  bool paper = true;               ///< the paper's report (its text sets the section against the paper)
};

struct RobustnessSection {
  std::string markdown;       ///< the section's text, without its heading (the same for the same inputs)
  std::int64_t runs = 0;      ///< closed loops run
  double tunings_s = 0;       ///< resolving the tunings (PSO)
  double runs_s = 0;          ///< running them
};

/// Loads the campaign file (before the long steps, so a bad file fails at once) and returns the
/// name of the model its base flies; throws control::ConfigError naming the file and key.
std::string robustness_campaign_model(const std::filesystem::path& campaign);

/// Throws std::runtime_error (naming the campaign file or the database) when a step fails.
RobustnessSection robustness_section(const RobustnessOptions& o);

}  // namespace tsmpc::reproduce
