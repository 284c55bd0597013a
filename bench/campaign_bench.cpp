// campaign_bench: the campaign runner against the nominal in-process loop, in the same sitting.
//   nominal     run_closed_loop of deploy/config/paper-step.yaml (the model is the plant),
//               controllers built once, 1 thread: steps/s
//   perturbed   the same loop on the campaign's base scenario (mismatch + gust + noise), 1 thread
//   campaign    run_campaign of the default campaign (tests/campaign/default-campaign.yaml,
//               1000 runs of 100 samples) into a fresh database, with 1 and with 2 jobs
// The four are interleaved, repeated --reps times; medians and p99 (nearest rank) are printed,
// and the ratios: campaign steps/s at 1 job / nominal, and 2-job / (2 x 1-job) throughput.
// Wall time and CPU time (getrusage, user + system, of the thread for the loops and of the
// process for the campaigns) are both reported: on a machine shared with other work the wall
// time measures the machine, the CPU time per step measures the code.
//   campaign_bench [--campaign FILE] [--samples N] [--reps R] [--loop-runs K] [--jobs-max J]
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <algorithm>
#include <filesystem>
#include <thread>
#include <string>
#include <vector>

#include "campaign/runner.hpp"
#include "control/closed_loop.hpp"
#include "metrics/indexes.hpp"

using namespace tsmpc;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double cpu_s(int who) {
  rusage u{};
  getrusage(who, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// steps/s of `runs` closed loops of cfg on one thread, controllers built once (outside the timing);
// cvode_per_step receives the CVODE internal steps per sample (where the plant's time goes).
double loop_steps_per_s(const control::SystemConfig& cfg, int runs, double* cvode_per_step, double* steps_per_cpu_s) {
  auto ctl = control::make_controllers(cfg, cfg.tuning);
  long steps = 0, cvode = 0;
  const double c0 = cpu_s(RUSAGE_THREAD);
  const auto t0 = Clock::now();
  for (int r = 0; r < runs; ++r) {
    const auto res = control::run_closed_loop(cfg, ctl);
    steps += static_cast<long>(res.steps.size());
    cvode += res.integrator_steps;
  }
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  *steps_per_cpu_s = double(steps) / (cpu_s(RUSAGE_THREAD) - c0);
  *cvode_per_step = double(cvode) / double(steps);
  return double(steps) / s;
}

struct CampaignTime {
  double s, runs_per_s, steps_per_s, steps_per_cpu_s;
  long failed;
};

CampaignTime campaign_time(const campaign::CampaignSpec& spec, std::int64_t samples, int jobs, const fs::path& db) {
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(db.string() + suffix);
  campaign::RunOptions o;
  o.out = db;
  o.samples = samples;
  o.jobs = jobs;
  const double c0 = cpu_s(RUSAGE_SELF);
  const auto t0 = Clock::now();
  const auto s = campaign::run_campaign(spec, o);
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  const double cpu = cpu_s(RUSAGE_SELF) - c0;
  if (!s.complete) throw std::runtime_error("campaign incomplete");
  return {wall, double(s.done) / wall, double(s.steps) / wall, double(s.steps) / cpu, static_cast<long>(s.failed)};
}

void print(const char* name, const std::vector<double>& v, const char* unit) {
  const auto s = metrics::summarize(v);
  std::printf("  %-34s median %10.1f  p99 %10.1f  (min %.1f, max %.1f) %s\n", name, s.median, s.p99,
              *std::min_element(v.begin(), v.end()), s.max, unit);
}

}  // namespace

int main(int argc, char** argv) {
  std::string campaign_file = TSMPC_SOURCE_DIR "/tests/campaign/default-campaign.yaml";
  std::string nominal_file = TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml";
  std::int64_t samples = 1000;
  int reps = 5, loop_runs = 100, jobs_max = 2;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--campaign") campaign_file = argv[i + 1];
    else if (k == "--samples") samples = std::stoll(argv[i + 1]);
    else if (k == "--reps") reps = std::stoi(argv[i + 1]);
    else if (k == "--loop-runs") loop_runs = std::stoi(argv[i + 1]);
    else if (k == "--jobs-max") jobs_max = std::stoi(argv[i + 1]);
    else {
      std::fprintf(stderr, "campaign_bench: unknown option %s\n", k.c_str());
      return 2;
    }
  }
  if (reps < 1 || samples < 1 || loop_runs < 1 || jobs_max < 1) {
    std::fprintf(stderr, "campaign_bench: --reps, --samples, --loop-runs and --jobs-max must be >= 1\n");
    return 2;
  }
  const auto spec = campaign::load_campaign(campaign_file);
  const auto nominal = control::load_system_config(nominal_file);
  control::SystemConfig perturbed = spec.base;
  perturbed.tuning = campaign::resolve_tuning(spec, spec.tunings.front());
  const fs::path db = fs::temp_directory_path() / ("campaign_bench-" + std::to_string(::getpid()) + ".db");

  std::vector<double> nom, per, nom_cpu, per_cpu;
  std::vector<std::vector<double>> wall(jobs_max + 1), rps(jobs_max + 1), sps(jobs_max + 1), scpu(jobs_max + 1);
  long failed = 0;
  double cvode_nom = 0, cvode_per = 0;
  for (int r = 0; r < reps; ++r) {
    double c = 0;
    nom.push_back(loop_steps_per_s(nominal, loop_runs, &cvode_nom, &c));
    nom_cpu.push_back(c);
    per.push_back(loop_steps_per_s(perturbed, loop_runs, &cvode_per, &c));
    per_cpu.push_back(c);
    for (int j = 1; j <= jobs_max; ++j) {
      const auto c = campaign_time(spec, samples, j, db);
      wall[j].push_back(c.s);
      rps[j].push_back(c.runs_per_s);
      sps[j].push_back(c.steps_per_s);
      scpu[j].push_back(c.steps_per_cpu_s);
      failed = c.failed;
      std::fprintf(stderr, "campaign_bench: rep %d/%d, %d job(s): %.2f s\n", r + 1, reps, j, c.s);
    }
  }
  for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(db.string() + suffix);

  std::printf("campaign_bench: %s, %lld runs x %d samples (%lld failed), %d repetitions, %u hardware threads\n",
              spec.name.c_str(), static_cast<long long>(samples * static_cast<std::int64_t>(spec.tunings.size())),
              spec.base.scenario.steps, static_cast<long long>(failed), reps, std::thread::hardware_concurrency());
  print("nominal loop, 1 thread", nom, "steps/s");
  print("nominal loop: per CPU second", nom_cpu, "steps/CPU-s");
  print("perturbed loop, 1 thread", per, "steps/s");
  print("perturbed loop: per CPU second", per_cpu, "steps/CPU-s");
  std::printf("  CVODE internal steps per sample: nominal %.2f, perturbed %.2f\n", cvode_nom, cvode_per);
  for (int j = 1; j <= jobs_max; ++j) {
    const std::string n = "campaign, " + std::to_string(j) + " job(s)";
    print((n + ": wall").c_str(), wall[j], "s");
    print((n + ": runs/s").c_str(), rps[j], "runs/s");
    print((n + ": steps/s").c_str(), sps[j], "steps/s");
    print((n + ": per CPU second").c_str(), scpu[j], "steps/CPU-s");
  }
  const double m_nom = metrics::summarize(nom).median, m_per = metrics::summarize(per).median;
  const double m1 = metrics::summarize(sps[1]).median;
  std::printf("ratios (medians): perturbed / nominal loop %.3f; campaign 1 job / nominal loop %.3f; "
              "campaign 1 job / perturbed loop %.3f\n",
              m_per / m_nom, m1 / m_nom, m1 / m_per);
  const double c1 = metrics::summarize(scpu[1]).median;
  std::printf("ratios per CPU second (medians): perturbed / nominal loop %.3f; campaign 1 job / nominal loop %.3f\n",
              metrics::summarize(per_cpu).median / metrics::summarize(nom_cpu).median,
              c1 / metrics::summarize(nom_cpu).median);
  for (int j = 2; j <= jobs_max; ++j)
    std::printf("scaling: campaign %d jobs / (%d x 1 job) throughput %.3f (wall); CPU per step %d jobs / 1 job %.3f\n", j,
                j, metrics::summarize(rps[j]).median / (j * metrics::summarize(rps[1]).median), j,
                c1 / metrics::summarize(scpu[j]).median);
  std::printf("projection on an otherwise idle machine (CPU time / jobs): %lld runs in %.2f s at 1 job, %.2f s at %d jobs\n",
              static_cast<long long>(samples * static_cast<std::int64_t>(spec.tunings.size())),
              double(samples * spec.base.scenario.steps) * double(spec.tunings.size()) / c1,
              double(samples * spec.base.scenario.steps) * double(spec.tunings.size()) /
                  (jobs_max * metrics::summarize(scpu[jobs_max]).median),
              jobs_max);
  return 0;
}
