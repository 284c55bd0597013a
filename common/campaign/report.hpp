#pragma once
// The analysis of a campaign database (`tsmpc-analyze campaign`, docs/robustness.md): per tuning
// the median, p95 and worst of every index, the failure rates with Wilson intervals, the largest
// mismatch each tuning survives, a verdict computed from those numbers, and the writers (Markdown,
// CSV, JSON) and gnuplot plots of all of it. Plain functions over small structs, so the numbers
// and the verdict are unit-tested on hand-made runs (tests/campaign_report).
#include <cstddef>
#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "campaign/campaign_db.hpp"

namespace tsmpc::campaign {

/// z of the two-sided 95 % normal interval, the level of every interval of the report.
inline constexpr double kZ95 = 1.959963984540054;

/// k of n, with the Wilson score interval at kZ95: centre (p + z²/2n)/(1 + z²/n), half width
/// z/(1 + z²/n)·sqrt(p(1 - p)/n + z²/4n²). n = 0 gives rate NaN and the interval [0, 1].
struct Proportion {
  std::size_t k = 0;  ///< runs with the property
  std::size_t n = 0;  ///< runs considered
  double rate = 0;    ///< k / n
  double lo = 0;      ///< lower bound of the 95 % Wilson interval
  double hi = 1;      ///< upper bound
};
Proportion wilson(std::size_t k, std::size_t n, double z = kZ95);
/// True when a's interval lies entirely below b's (a.hi < b.lo): "a is lower than b" may be said.
bool separated_below(const Proportion& a, const Proportion& b);

/// Order statistics of one sample. median: the middle value, or the mean of the two middle ones
/// (as metrics::summarize); p95: nearest rank, the ceil(0.95 n)-th smallest (an observed value);
/// min, max. NaN everywhere for an empty sample.
struct Quantiles {
  std::size_t n = 0;  ///< values
  double median = 0, p95 = 0, min = 0, max = 0;
};
Quantiles quantiles(std::vector<double> values);

/// The indexes of a run the report summarises: the four step indexes of each output, the three
/// control indexes of each input, and max_abs_error.
inline const std::vector<std::string> kRunIndexes{"RT", "ST", "OV", "SE", "VARU", "CSE", "CEE"};
inline constexpr const char* kMaxAbsError = "max_abs_error";
/// RT, ST, OV, SE: one per output of the model (VARU, CSE, CEE: one per input).
bool output_index(const std::string& index);
/// The outputs or the inputs `index` has one value per.
const std::vector<Channel>& channels_of(const std::string& index, const CampaignModel& m);

/// Index id: INDEX.CHANNEL with the channel an output's name (RT, ST, OV, SE) or an input's
/// (VARU, CSE, CEE), e.g. "ST.theta", "CEE.tau_psi"; or "max_abs_error" (channel -1).
struct IndexId {
  std::string index;    ///< RT, ST, OV, SE, VARU, CSE, CEE or max_abs_error
  int channel = -1;     ///< 0-based output or input; -1 for max_abs_error
  std::string channel_name;  ///< that output's or input's name
  std::string unit;     ///< unit_of (index_id and parse_index_id fill it)
  std::string name() const;
};
/// The id of `index` on output or input `channel` of m (-1 for max_abs_error); std::invalid_argument
/// when m has no such channel.
IndexId index_id(const std::string& index, int channel, const CampaignModel& m);
/// Parses "ST.theta" or "max_abs_error" against m's channels; throws std::invalid_argument naming
/// the text and the channels otherwise.
IndexId parse_index_id(const std::string& text, const CampaignModel& m);
/// Every id, channel-major within each index: RT.<output 1> ... RT.<output ny> ST.<output 1> ...
/// VARU.<input 1> ... CEE.<input nu>, max_abs_error.
std::vector<IndexId> all_index_ids(const CampaignModel& m);
/// The unit of id's values: s, %, the output's unit, its square (VARU), its square times s (CSE,
/// CEE); max_abs_error the outputs' unit when they share one ("" otherwise).
std::string unit_of(const IndexId& id, const CampaignModel& m);
/// The value of id in run r (NaN when undefined).
double index_of(const RunRow& r, const IndexId& id);
/// Lower is better for every run index (analysis::lower_is_better; SDI would be the exception).
bool lower_is_better(const IndexId& id);

/// One index of one tuning, over the runs that did not diverge (status "ok").
struct IndexStats {
  IndexId id;
  std::size_t undefined = 0;  ///< of those runs, how many had no value (e.g. ST of an unsettled output)
  Quantiles q;                ///< over the defined values
  double worst = 0;           ///< max for lower-is-better indexes, min otherwise (NaN: no value)
};

/// Failure rates of one tuning, each over all its runs.
struct FailureStats {
  Proportion diverged;     ///< flag diverged or status "diverged"
  Proportion outside;      ///< a premise left the T-S sector
  Proportion saturated;    ///< a command on a bound longer than the campaign's limit
  Proportion not_settled;  ///< some output outside its 2 % band at the end
  Proportion error;        ///< status "error" (the run threw)
  Proportion failed;       ///< any of the above (failed(r))
};
/// A run failed: its failed flag, a diverged flag, or a status other than "ok".
bool failed(const RunRow& r);

/// "Largest mismatch survived" for one plant.scale.* factor: the largest tested |scale - 1| such
/// that every run of the tuning with |scale - 1| at or below it did not fail. Other factors are
/// not held fixed, so a failure caused by them counts too: the figure is conservative.
struct MismatchSurvival {
  std::string factor;          ///< e.g. plant.scale.Ixx
  std::size_t runs = 0;        ///< runs that carry the factor
  double max_tested = 0;       ///< largest |scale - 1| tested
  double survived = 0;         ///< NaN: the smallest tested deviation already failed
  double first_failure = 0;    ///< smallest |scale - 1| of a failed run (NaN: none failed)
  bool all_survived = false;   ///< no run failed: survived == max_tested (a lower bound only)
};
/// For the runs of one tuning; factor values must be finite (std::invalid_argument naming the run).
MismatchSurvival mismatch_survival(const std::vector<RunRow>& runs, const std::string& factor);

/// Everything the report says about one tuning.
struct TuningStats {
  std::string name;                      ///< from the campaign file
  std::string method;                    ///< tunings.method
  std::size_t runs = 0;                  ///< all runs
  std::size_t analysed = 0;              ///< runs with status "ok" (the index statistics use these)
  double nominal_sdi = 0;                ///< %, SDI of the tuning on the nominal model (NaN: unavailable)
  FailureStats failures;
  std::vector<IndexStats> indexes;       ///< all_index_ids() order
  std::vector<MismatchSurvival> mismatch;  ///< one per plant.scale.* factor of the campaign
  std::string worst_run;                 ///< run_key of the worst run (see worst_run)
  const IndexStats* find(const IndexId& id) const;
};

/// The worst run of a set: diverged or errored runs first, then other failed runs, then the
/// largest value of `primary` (NaN last within a group); ties by run_key. Empty set: nullopt.
std::optional<std::size_t> worst_run(const std::vector<RunRow>& runs, const IndexId& primary);

/// Statistics of one tuning's runs (of model m). mismatch_factors: the plant.scale.* factors to survey.
TuningStats tuning_stats(const std::string& name, const std::vector<RunRow>& runs,
                         const std::vector<std::string>& mismatch_factors, const IndexId& primary,
                         const CampaignModel& m);

/// The verdict, from the statistics alone. Rule: the tuning with the lowest failure rate is the
/// more robust when its Wilson interval lies below every other tuning's; otherwise, among the
/// tunings whose intervals overlap the lowest one's, the lowest median of the primary index
/// (analysis::same_value ties are stated as ties). Fewer than two tunings: no comparison.
struct Verdict {
  enum class Basis { failure_rate, primary_median, tie, none };
  Basis basis = Basis::none;
  std::vector<std::string> winners;   ///< one name, or the tied ones; empty for none
  std::vector<std::string> contenders;  ///< the tunings the median decided between (basis primary_median/tie)
  std::string text;                   ///< the generated paragraph (Markdown)
};
Verdict decide(const std::vector<TuningStats>& tunings, const IndexId& primary);

struct ReportOptions {
  IndexId primary{kMaxAbsError, -1, "", ""};  ///< the index the verdict and the worst run use (its index
                                      ///< and channel; build_report names it by the model)
};

/// The whole analysis of a campaign database.
struct CampaignReport {
  std::filesystem::path file;           ///< the database
  CampaignInfo info;
  std::vector<std::string> factors;     ///< every factor name of the runs, sorted
  std::vector<std::string> mismatch_factors;  ///< those starting with plant.scale.
  std::vector<std::string> varied_factors;    ///< those with two or more distinct values (plotted)
  std::vector<TuningStats> tunings;     ///< campaign order of the tunings table (name order)
  std::vector<RunRow> runs;             ///< every run, ordered by tuning, sample
  IndexId primary;
  Verdict verdict;
  bool trajectories = false;            ///< the database kept trajectories (--trajectories)
  std::vector<std::string> warnings;    ///< e.g. a tuning without runs, SDI unavailable
};

/// Builds the report from runs and info (no database needed: the tests use hand-made runs); the
/// channels are info.model's. A primary index on a channel the model does not have is
/// std::invalid_argument.
CampaignReport build_report(const CampaignInfo& info, std::vector<RunRow> runs, const ReportOptions& options = {});
/// Reads the database (CampaignReader) and builds the report. Throws std::runtime_error naming
/// the file when it cannot be read, and when it holds no run.
CampaignReport analyze_campaign(const CampaignReader& reader, const ReportOptions& options = {});

/// campaign.md: summary, failures, survived mismatch, index tables, verdict, plot list.
/// Image links are relative to the directory of the PNGs (plot_campaign's dir).
void write_markdown(std::ostream& out, const CampaignReport& report);
/// One file each, written atomically enough for a report (throw std::runtime_error naming it):
/// indexes.csv (tuning,index,channel,runs,undefined,median,p95,worst,min,max),
/// failures.csv (tuning,flag,k,n,rate,wilson_lo,wilson_hi), mismatch.csv
/// (tuning,factor,runs,max_tested,survived,first_failure,all_survived), campaign.json.
/// The short form (tsmpc-reproduce, docs/robustness.md): one row per tuning with its failures and
/// interval, divergences, unsettled runs, the primary index's median / p95 / worst and the largest
/// mismatch survived per plant.scale.* factor, then the verdict paragraph.
void write_summary_markdown(std::ostream& out, const CampaignReport& report);
void write_indexes_csv(const std::filesystem::path& file, const CampaignReport& report);
void write_failures_csv(const std::filesystem::path& file, const CampaignReport& report);
void write_mismatch_csv(const std::filesystem::path& file, const CampaignReport& report);
void write_json(const std::filesystem::path& file, const CampaignReport& report);

struct CampaignPlotOptions {
  int width = 1000, height = 750;   ///< pixels of every PNG
  std::string gnuplot = "gnuplot";  ///< program (searched in PATH)
};
/// The PNGs into dir: box_<INDEX>.png (one box per tuning, a panel per channel; box_max_abs_error
/// one panel), vs_<factor>.png for each varied factor (every index on its worst channel against
/// the factor, one point per run, failed runs marked), worst_<tuning>.png (the worst run's trajectory, only when the
/// database kept trajectories: `reader` non-null). Returns the files written.
std::vector<std::filesystem::path> plot_campaign(const CampaignReport& report, const CampaignReader* reader,
                                                 const std::filesystem::path& dir,
                                                 const CampaignPlotOptions& options = {});
/// File names plot_campaign may write for this report (for the output-onto-input check).
std::vector<std::string> plot_files(const CampaignReport& report);
/// A file-name-safe form of a tuning or factor name ([A-Za-z0-9._-], others as '_').
std::string file_safe(const std::string& name);

}  // namespace tsmpc::campaign
