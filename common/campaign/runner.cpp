#include "campaign/runner.hpp"

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <ctime>
#include <exception>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "campaign/sampling.hpp"
#include "metrics/indexes.hpp"

namespace tsmpc::campaign {

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char b[32];
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return b;
}
}  // namespace

Shard parse_shard(const std::string& text) {
  const auto slash = text.find('/');
  auto bad = [&](const std::string& why) -> Shard {
    throw std::invalid_argument("--shard " + text + ": " + why + " (shards are 1-based: i/N with 1 <= i <= N)");
  };
  if (slash == std::string::npos) return bad("must be i/N");
  Shard s;
  try {
    std::size_t a = 0, b = 0;
    const std::string si = text.substr(0, slash), sn = text.substr(slash + 1);
    s.index = std::stoi(si, &a);
    s.count = std::stoi(sn, &b);
    if (a != si.size() || b != sn.size()) return bad("must be i/N");
  } catch (const std::logic_error&) {
    return bad("must be i/N");
  }
  if (s.count < 1) return bad("N must be >= 1");
  if (s.index < 1 || s.index > s.count) return bad("i out of range");
  return s;
}

CampaignModel campaign_model(const model::Model& m) {
  CampaignModel c;
  c.name = m.name();
  for (const auto& o : m.outputs()) c.outputs.push_back({o.name, o.unit});
  for (const auto& i : m.inputs()) c.inputs.push_back({i.name, i.unit});
  return c;
}

std::map<std::string, std::string> campaign_meta(const CampaignSpec& spec, std::int64_t samples, const Shard& shard) {
  std::map<std::string, std::string> meta{
      {"schema_version", std::to_string(kCampaignSchemaVersion)},
      {"name", spec.name},
      {"file", spec.file.string()},
      {"file_text", spec.text},
      {"file_hash", spec.hash},
      {"base_scenario", spec.base_file.string()},
      {"base_text", spec.base.source_text},
      {"samples", std::to_string(samples)},
      {"sampling", to_string(spec.sampling)},
      {"seed", std::to_string(spec.seed)},
      {"shard", std::to_string(shard.index) + "/" + std::to_string(shard.count)},
      {"created_at", utc_now()},
      {"model_sha256", spec.base.model->sha256()},
      {"model_text", spec.base.model->text()},
  };
  put_model(meta, campaign_model(*spec.base.model));
  return meta;
}

std::string tuning_yaml(const control::TuningSet& t) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << control::tuning_to_yaml(t);
  return std::string(out.c_str()) + "\n";
}

control::TuningSet parse_tuning_yaml(const std::string& yaml, const std::string& where, const model::Model& m) {
  try {
    return control::parse_tuning(YAML::Load(yaml), where, m);
  } catch (const YAML::Exception& e) {
    throw control::ConfigError(where + ": malformed tuning YAML: " + e.what());
  }
}

control::TuningSet resolve_tuning(const CampaignSpec& spec, const TuningSpec& t,
                                  const std::function<void(const std::string&)>& log) {
  auto say = [&](const std::string& m) {
    if (log) log(m);
  };
  switch (t.method) {
    case TuningSpec::Method::Manual: {
      control::TuningSet s;
      s.method = "manual";
      s.regions.resize(static_cast<std::size_t>(spec.base.model->nv()));
      for (std::size_t j = 0; j < s.regions.size(); ++j) {
        auto& r = s.regions[j];
        r.region = static_cast<int>(j) + 1;
        r.nc = t.nc;
        r.np = t.np;
        r.lambda = t.lambda.replicate(t.nc, 1);
      }
      return s;
    }
    case TuningSpec::Method::File:
      say("tuning " + t.name + ": reading " + t.file.string());
      return control::load_tuning_file(t.file.string(), *spec.base.model);
    case TuningSpec::Method::Analytical: {
      say("tuning " + t.name + ": analytical tuner on the base configuration");
      const auto r = tuning::tune_analytical(spec.base, t.analytical);
      say("tuning " + t.name + ": done in " + std::to_string(r.wall_time_s) + " s");
      return r.tuning;
    }
    case TuningSpec::Method::Pso: {
      say("tuning " + t.name + ": PSO on the base configuration (" + std::to_string(t.pso.population) + " x " +
          std::to_string(t.pso.iterations) + ", seed " + std::to_string(t.pso.seed) + ")");
      const auto r = tuning::run_pso(spec.base, t.pso);
      say("tuning " + t.name + ": done in " + std::to_string(r.wall_time_s) + " s, " + std::to_string(r.simulations) +
          " simulations, best cost " + std::to_string(r.best_cost));
      return r.tuning;
    }
  }
  throw std::logic_error("resolve_tuning: unknown method");
}

namespace {

// A row of the model's sizes with every index undefined.
RunRow undefined_row(const model::Model& m) {
  RunRow row;
  row.outputs.resize(static_cast<std::size_t>(m.ny()));
  row.inputs.resize(static_cast<std::size_t>(m.nu()));
  row.max_abs_error = kNaN;
  return row;
}

RunRow unfinished(const model::Model& m, const char* status, const std::exception& e, bool diverged) {
  RunRow row = undefined_row(m);
  row.status = status;
  row.diverged = diverged;
  row.failed = true;
  row.error = e.what();
  return row;
}


// y(k), y_des(k), k = 0..N (true outputs); false when a true state is not finite.
bool true_outputs(const control::ClosedLoopResult& res, const control::SystemConfig& cfg,
                  std::vector<std::vector<double>>& y, std::vector<std::vector<double>>& yd) {
  const control::Scenario& sc = cfg.scenario;
  const control::OutputMat C = cfg.model->C();
  const int N = static_cast<int>(res.steps.size()), ny = cfg.model->ny();
  bool finite = res.final_state.allFinite();
  y.assign(ny, std::vector<double>(N + 1));
  yd.assign(ny, std::vector<double>(N + 1));
  const Eigen::VectorXd yd_end = sc.reference_at(N);
  for (int k = 0; k <= N; ++k) {
    const Eigen::VectorXd& x = k < N ? res.steps[k].x_true : res.final_state;
    const Eigen::VectorXd& r = k < N ? res.steps[k].y_des : yd_end;
    finite = finite && x.allFinite();
    const control::OutputVec yk = C * x;
    for (int i = 0; i < ny; ++i) {
      y[i][k] = yk[i];
      yd[i][k] = r[i];
    }
  }
  return finite;
}

// Steps outside the premise bounds and the longest run of commands on an input bound.
void memberships_and_saturation(const CampaignSpec& spec, const control::SystemConfig& cfg,
                                const control::ClosedLoopResult& res, RunRow& row) {
  std::vector<int> run(static_cast<std::size_t>(cfg.model->nu()), 0);
  for (const auto& s : res.steps) {
    if (s.mem.outside()) ++row.outside_steps;
    for (int i = 0; i < cfg.model->nu(); ++i) {
      const double lo = cfg.bounds.u_min[i], hi = cfg.bounds.u_max[i];
      const double tol = spec.failure.saturation_tolerance * (hi - lo);
      const double u = s.blend.u[i];
      run[i] = (std::abs(u - hi) <= tol || std::abs(u - lo) <= tol) ? run[i] + 1 : 0;
      row.longest_saturation = std::max<std::int64_t>(row.longest_saturation, run[i]);
    }
  }
  row.outside = row.outside_steps > 0;
  row.saturated = row.longest_saturation > spec.failure.saturation_samples;
}

// Output i's step indexes over the segment from k0 (after the last reference change).
void output_indexes(const control::ClosedLoopResult& res, const control::Scenario& sc, int i, int k0,
                    const std::vector<double>& y, RunRow& row) {
  const int N = static_cast<int>(res.steps.size());
  auto& ch = row.outputs[i];
  const std::span<const double> seg(y.data() + k0, y.size() - k0);
  const double y0 = y[k0], r = sc.reference_at(N)[i];
  if (r != y0) {
    try {
      const auto st = metrics::step_indexes(seg, sc.Ts, y0, r);
      ch.rt = st.rise_time;
      ch.st = st.settling_time;
      ch.ov = st.overshoot_pct;
      ch.se = st.static_error;
      if (!st.settled) row.not_settled = true;
    } catch (const std::invalid_argument&) {
      ch.se = std::abs(r - y[N]);
    }
  } else {
    ch.se = std::abs(r - y[N]);
  }
}

// Input j's control indexes over the run.
void input_indexes(const control::ClosedLoopResult& res, const control::Scenario& sc, int j, RunRow& row) {
  const int N = static_cast<int>(res.steps.size());
  if (N == 0) return;
  auto& ch = row.inputs[j];
  std::vector<double> u(N);
  for (int k = 0; k < N; ++k) u[k] = res.steps[k].blend.u[j];
  try {
    const auto ci = metrics::control_indexes(u, sc.Ts, sc.u_prev0[j]);
    ch.varu = ci.varu;
    ch.cse = ci.cse;
    ch.cee = ci.cee;
  } catch (const std::invalid_argument&) {
  }
}

void trajectory(const control::ClosedLoopResult& res, const model::Model& m, std::vector<TrajectoryRow>& traj) {
  const int N = static_cast<int>(res.steps.size()), ny = m.ny(), nu = m.nu();
  const control::OutputMat C = m.C();
  traj.resize(N);
  for (int k = 0; k < N; ++k) {
    const auto& s = res.steps[k];
    auto& t = traj[k];
    t.step = k;
    t.t = s.t;
    const control::OutputVec y = C * s.x_true, y_meas = C * s.x;
    t.y.assign(y.data(), y.data() + ny);
    t.y_meas.assign(y_meas.data(), y_meas.data() + ny);
    t.y_des.assign(s.y_des.data(), s.y_des.data() + ny);
    t.u.assign(s.blend.u.data(), s.blend.u.data() + nu);
    t.d.assign(s.disturbance.data(), s.disturbance.data() + nu);
  }
}

}  // namespace

RunRow evaluate_run(const CampaignSpec& spec, const control::SystemConfig& cfg, control::Controllers& controllers,
                    std::vector<TrajectoryRow>* traj, long* steps_out) {
  control::ClosedLoopResult res;
  try {
    res = control::run_closed_loop(cfg, controllers);
  } catch (const std::runtime_error& e) {  // the plant: CVODE failed
    return unfinished(*cfg.model, "diverged", e, true);
  } catch (const std::invalid_argument& e) {  // a non-finite command
    return unfinished(*cfg.model, "diverged", e, true);
  } catch (const std::exception& e) {
    return unfinished(*cfg.model, "error", e, false);
  }
  RunRow row = undefined_row(*cfg.model);
  const int ny = cfg.model->ny(), nu = cfg.model->nu();
  const auto& sc = cfg.scenario;
  const int N = static_cast<int>(res.steps.size());
  row.steps = N;
  if (steps_out) *steps_out += N;

  std::vector<std::vector<double>> y, yd;
  const bool finite = true_outputs(res, cfg, y, yd);
  double worst = 0;
  for (int k = 0; k <= N; ++k)
    for (int i = 0; i < ny; ++i) worst = std::max(worst, std::abs(y[i][k] - yd[i][k]));
  if (!finite || !(worst <= spec.failure.divergence_rad)) {
    row.diverged = true;
    row.status = "diverged";
    row.error = !finite ? "non-finite true state"
                        : "|y - y_des| = " + std::to_string(worst) + " > failure.divergence_rad (in the outputs' units)";
  }
  memberships_and_saturation(spec, cfg, res, row);

  // The segment after the last reference change.
  const control::OutputVec yd_end = sc.reference_at(N);
  int k0 = N;
  while (k0 > 0 && (res.steps[k0 - 1].y_des - yd_end).cwiseAbs().maxCoeff() == 0) --k0;
  if (finite) {
    for (int i = 0; i < ny; ++i) output_indexes(res, sc, i, k0, y[i], row);
    for (int j = 0; j < nu; ++j) input_indexes(res, sc, j, row);
    const int from = std::min(N, k0 + static_cast<int>(std::lround(spec.settle_window_s / sc.Ts)));
    double m = 0;
    for (int k = from; k <= N; ++k)
      for (int i = 0; i < ny; ++i) m = std::max(m, std::abs(y[i][k] - yd[i][k]));
    row.max_abs_error = m;
  }
  row.failed = row.diverged || row.outside || row.saturated || row.not_settled;
  if (traj) trajectory(res, *cfg.model, *traj);
  return row;
}

namespace {

struct Job {
  std::int64_t sample;
  int tuning;
};

struct Finished {
  RunRow row;
  std::vector<TrajectoryRow> traj;
};

}  // namespace

namespace {

// The number of samples (the file's, or --samples for lhs); the options checked.
std::int64_t sample_count(const CampaignSpec& spec, const RunOptions& opt) {
  if (opt.samples < 0) throw std::invalid_argument("--samples: must be >= 1, got " + std::to_string(opt.samples));
  std::int64_t samples = spec.samples;
  if (opt.samples > 0) {
    if (spec.sampling == Sampling::Grid)
      throw std::invalid_argument("--samples: not used with sampling: grid (the grid has " + std::to_string(spec.samples) + " points)");
    samples = opt.samples;
  }
  if (samples < 1) throw std::invalid_argument(spec.file.string() + ": samples: missing (give samples: in the file or --samples N)");
  if (opt.shard.count < 1 || opt.shard.index < 1 || opt.shard.index > opt.shard.count)
    throw std::invalid_argument("--shard " + std::to_string(opt.shard.index) + "/" + std::to_string(opt.shard.count) +
                                ": out of range (1-based: 1 <= i <= N)");
  if (opt.jobs < 0) throw std::invalid_argument("--jobs: must be >= 0 (0 = all cores)");
  return samples;
}

// The tunings: from the database, else resolved and stored, then read back from the text.
std::vector<control::TuningSet> campaign_tunings(const CampaignSpec& spec, const RunOptions& opt, CampaignWriter& db) {
  std::vector<control::TuningSet> tunings;
  const auto stored = db.tunings();
  for (const auto& t : spec.tunings) {
    auto it = stored.find(t.name);
    std::string yaml;
    if (it != stored.end()) {
      yaml = it->second.second;
      if (opt.log) opt.log("tuning " + t.name + ": from " + opt.out.string());
    } else {
      yaml = tuning_yaml(resolve_tuning(spec, t, opt.log));
      db.put_tuning(t.name, to_string(t.method), yaml);
    }
    tunings.push_back(parse_tuning_yaml(yaml, opt.out.string() + ": tunings." + t.name, *spec.base.model));
  }
  return tunings;
}

// The shard's jobs not yet in the database (sum.total and sum.skipped counted).
std::vector<Job> pending_jobs(const CampaignSpec& spec, const RunOptions& opt, std::int64_t samples, CampaignWriter& db,
                              RunSummary& sum) {
  std::set<std::string> have;
  for (auto& k : db.run_keys()) have.insert(std::move(k));
  std::vector<Job> jobs;
  for (std::int64_t s = opt.shard.index - 1; s < samples; s += opt.shard.count)
    for (int t = 0; t < static_cast<int>(spec.tunings.size()); ++t) {
      ++sum.total;
      if (have.count(spec.tunings[t].name + "/" + std::to_string(s)))
        ++sum.skipped;
      else
        jobs.push_back({s, t});
    }
  return jobs;
}

// The worker threads (each runs jobs[next++] until `limit`) and the queue of finished runs the
// calling thread writes.
struct Pool {
  const CampaignSpec& spec;
  const RunOptions& opt;
  const std::vector<control::TuningSet>& tunings;
  const std::vector<std::vector<double>>& values;
  const std::vector<Job>& jobs;
  std::int64_t limit = 0;
  Pool(const CampaignSpec& s, const RunOptions& o, const std::vector<control::TuningSet>& t,
       const std::vector<std::vector<double>>& v, const std::vector<Job>& j, std::int64_t l)
      : spec(s), opt(o), tunings(t), values(v), jobs(j), limit(l) {}
  std::mutex mu;
  std::condition_variable cv;
  std::vector<Finished> queue;
  std::atomic<std::int64_t> next{0};
  std::atomic<bool> abort{false};
  std::atomic<long> steps{0};
  int running = 0;
  std::exception_ptr failure;

  bool stopped() const { return abort.load() || (opt.stop && opt.stop->load()); }

  // One job into a finished row.
  Finished run_job(const Job& j, control::SystemConfig& cfg, std::map<int, control::Controllers>& ctl, long& my_steps) {
    const auto w0 = Clock::now();
    Finished f;
    RunRow& r = f.row;
    const std::uint64_t seed = run_seed(spec.seed, j.sample);
    cfg.plant = apply_factors(spec.base.plant, spec.factors, values[j.sample], seed);
    auto it = ctl.find(j.tuning);
    if (it == ctl.end()) it = ctl.emplace(j.tuning, control::make_controllers(cfg, tunings[j.tuning])).first;
    r = evaluate_run(spec, cfg, it->second, opt.trajectories ? &f.traj : nullptr, &my_steps);
    r.tuning = spec.tunings[j.tuning].name;
    r.sample = j.sample;
    r.run_key = r.tuning + "/" + std::to_string(j.sample);
    r.seed = seed;
    for (std::size_t k = 0; k < spec.factors.size(); ++k) r.factors[spec.factors[k].name] = values[j.sample][k];
    r.wall_us = std::chrono::duration<double, std::micro>(Clock::now() - w0).count();
    return f;
  }

  void work() {
    try {
      control::SystemConfig cfg = spec.base;
      std::map<int, control::Controllers> ctl;
      long my_steps = 0;
      for (;;) {
        if (stopped()) break;
        const std::int64_t i = next.fetch_add(1);
        if (i >= limit) break;
        Finished f = run_job(jobs[i], cfg, ctl, my_steps);
        {
          std::lock_guard lk(mu);
          queue.push_back(std::move(f));
        }
        cv.notify_one();
      }
      steps += my_steps;
    } catch (...) {
      std::lock_guard lk(mu);
      if (!failure) failure = std::current_exception();
      abort = true;
    }
    {
      std::lock_guard lk(mu);
      --running;
    }
    cv.notify_one();
  }

  // Until every worker is done: the finished runs written in batches, progress every
  // progress_interval_s (and at the end). A write failure stops the workers; it is returned.
  std::exception_ptr write_all(CampaignWriter& db, Progress& p, Clock::time_point r0) {
    auto last_progress = Clock::now() - std::chrono::hours(1);
    std::int64_t shown = -1;  // done at the last progress call
    std::exception_ptr write_failure;
    for (;;) {
      std::vector<Finished> batch;
      bool finished = false;
      {
        std::unique_lock lk(mu);
        cv.wait_for(lk, std::chrono::duration<double>(std::max(0.05, opt.progress_interval_s)),
                    [&] { return !queue.empty() || running == 0; });
        batch.swap(queue);
        finished = running == 0 && batch.empty();
      }
      if (!batch.empty() && !write_failure) {
        std::vector<RunRow> rows;
        std::vector<std::vector<TrajectoryRow>> trajs;
        for (auto& f : batch) {
          if (f.row.failed) ++p.failed;
          rows.push_back(std::move(f.row));
          if (opt.trajectories) trajs.push_back(std::move(f.traj));
        }
        try {
          db.write(rows, trajs);
          p.done += static_cast<std::int64_t>(rows.size());
        } catch (...) {
          write_failure = std::current_exception();
          abort = true;
        }
      }
      if (opt.progress && ((finished && p.done != shown) || seconds_since(last_progress) >= opt.progress_interval_s)) {
        last_progress = Clock::now();
        shown = p.done;
        p.elapsed_s = seconds_since(r0);
        p.runs_per_s = p.elapsed_s > 0 ? double(p.done) / p.elapsed_s : 0.0;
        p.eta_s = p.runs_per_s > 0 ? double(p.todo - p.done) / p.runs_per_s : 0.0;
        opt.progress(p);
      }
      if (finished) return write_failure;
    }
  }
};

}  // namespace

void check_campaign_inputs(const CampaignSpec& spec, const RunOptions& opt) {
  const std::int64_t samples = sample_count(spec, opt);
  if (std::filesystem::exists(opt.out)) CampaignWriter db(opt.out, campaign_meta(spec, samples, opt.shard));
}

RunSummary run_campaign(const CampaignSpec& spec, const RunOptions& opt) {
  RunSummary sum;
  const std::int64_t samples = sample_count(spec, opt);
  sum.jobs = opt.jobs > 0 ? opt.jobs : std::max(1u, std::thread::hardware_concurrency());
  CampaignWriter db(opt.out, campaign_meta(spec, samples, opt.shard));
  const auto t0 = Clock::now();
  const std::vector<control::TuningSet> tunings = campaign_tunings(spec, opt, db);
  sum.resolve_s = seconds_since(t0);

  const auto values = campaign_samples(spec, samples);
  const std::vector<Job> jobs = pending_jobs(spec, opt, samples, db, sum);
  std::int64_t limit = static_cast<std::int64_t>(jobs.size());
  if (opt.tunings_only) limit = 0;
  if (opt.max_runs >= 0) limit = std::min(limit, opt.max_runs);

  Pool pool(spec, opt, tunings, values, jobs, limit);
  const auto r0 = Clock::now();
  Progress p;
  p.total = sum.total;
  p.skipped = sum.skipped;
  p.todo = limit;
  std::vector<std::thread> threads;
  const int nthreads = limit > 0 ? static_cast<int>(std::min<std::int64_t>(sum.jobs, limit)) : 0;
  pool.running = nthreads;
  for (int t = 0; t < nthreads; ++t) threads.emplace_back([&pool] { pool.work(); });
  const std::exception_ptr write_failure = pool.write_all(db, p, r0);
  for (auto& t : threads) t.join();
  if (write_failure) std::rethrow_exception(write_failure);
  if (pool.failure) std::rethrow_exception(pool.failure);

  sum.run_s = seconds_since(r0);
  sum.done = p.done;
  sum.failed = p.failed;
  sum.steps = pool.steps.load();
  sum.complete = sum.skipped + sum.done == sum.total;
  return sum;
}

}  // namespace tsmpc::campaign
