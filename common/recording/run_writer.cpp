#include <algorithm>

#include "recording/sqlite_util.hpp"

namespace tsmpc::recording {

using detail::Stmt;

// One prepared statement per table, prepared once on the constructor's thread and then used
// only by the worker thread.
struct RunWriter::Statements {
  explicit Statements(sqlite3* db)
      : begin(db, "BEGIN"),
        commit(db, "COMMIT"),
        rollback(db, "ROLLBACK"),
        run(db,
            "INSERT INTO runs(run_id, started_at, ended_at, mode, scenario, config_json, complete)"
            " VALUES(?1, ?2, NULL, ?3, ?4, ?5, 0)"),
        end_run(db, "UPDATE runs SET ended_at = ?2, complete = 1 WHERE run_id = ?1"),
        loop(db),
        config(db, "INSERT INTO controller_config VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)"),
        event(db, "INSERT INTO events VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)") {}

  // One queued item; true when it is a row (not a run's start or end).
  bool insert(const detail::Item& item) {
    return std::visit([this](const auto& x) { return row(x); }, item);
  }

  Stmt begin, commit, rollback, run, end_run;
  detail::LoopInserts loop;
  Stmt config, event;
  std::string run_id;  // the run rows are attributed to, as seen in queue order

 private:
  bool row(const RunInfo& r) {
    run_id = r.run_id;
    run.bind(1, r.run_id).bind(2, r.started_at).bind(3, r.mode).bind(4, r.scenario);
    run.bind(5, r.config_json).run();
    return false;
  }
  bool row(const detail::EndRun& e) {
    end_run.bind(1, run_id).bind(2, e.ended_at).run();
    return false;
  }
  bool row(const PlantStateRow& r) { loop.insert(run_id, r); return true; }
  bool row(const MembershipRow& r) { loop.insert(run_id, r); return true; }
  bool row(const LocalControlRow& r) { loop.insert(run_id, r); return true; }
  bool row(const CommandRow& r) { loop.insert(run_id, r); return true; }
  bool row(const ControllerConfigRow& r) {
    auto& q = config;
    q.bind(1, run_id).bind(2, r.region).bind(3, r.controller_id).bind(4, r.method);
    q.bind(5, r.nc).bind(6, r.np).bind(7, r.lambda_json).bind(8, r.strength);
    q.bind(9, r.received_step).run();
    return true;
  }
  bool row(const EventRow& r) {
    event.bind(1, run_id).bind(2, r.step).bind(3, r.kind).bind(4, r.source);
    event.bind(5, r.text);
    if (r.change) {
      event.bind(6, r.change->region).bind(7, r.change->from).bind(8, r.change->to).bind(9, r.change->strength);
    } else {
      event.bind_null(6).bind_null(7).bind_null(8).bind_null(9);
    }
    if (r.times) {
      event.bind(10, r.times->recv_ns).bind(11, r.times->src_ns);
    } else {
      event.bind_null(10).bind_null(11);
    }
    event.run();
    return true;
  }
};


RunWriter::RunWriter(const std::filesystem::path& file, WriterOptions options)
    : file_(file), options_(options) {
  options_.batch_rows = std::max<std::size_t>(options_.batch_rows, 1);
  db_ = detail::open_db(file_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX);
  try {
    detail::ensure_schema(db_.get(), file_);
    // WAL: a crash loses at most the open transaction, and readers never block the recorder.
    Stmt wal(db_.get(), "PRAGMA journal_mode = WAL");
    if (!wal.step() || wal.col_text(0) != "wal") throw std::runtime_error("cannot enable WAL");
    detail::exec(db_.get(), "PRAGMA synchronous = NORMAL");
    stmts_ = std::make_unique<Statements>(db_.get());
  } catch (const SchemaVersionError&) {
    throw;
  } catch (const std::exception& e) {
    throw std::runtime_error(file_.string() + ": " + e.what());
  }
  worker_ = std::thread([this] { run_loop(); });
}

RunWriter::~RunWriter() {
  {
    std::lock_guard lk(mu_);
    stop_ = true;
  }
  work_cv_.notify_all();
  worker_.join();  // the worker drains the queue before it exits
  stmts_.reset();  // statements before the connection they belong to
}

void RunWriter::enqueue(detail::Item item, bool is_row) {
  std::size_t size = 0;
  {
    std::lock_guard lk(mu_);
    if (is_row && !run_open_) throw std::logic_error("RunWriter::push before begin_run");
    if (auto why = detail::check_row(shape_, item)) throw std::invalid_argument(file_.string() + ": " + *why);
    queue_.push_back(std::move(item));
    ++enqueued_;
    if (is_row) ++stats_.rows_queued;
    size = queue_.size();
  }
  // Wake the worker only when it has something new to decide on.
  if (size == 1 || size >= options_.batch_rows) work_cv_.notify_one();
}

void RunWriter::begin_run(RunInfo info) {
  if (info.run_id.empty()) throw std::invalid_argument("RunWriter::begin_run: empty run_id");
  if (info.started_at.empty()) info.started_at = utc_now_iso8601();
  {
    std::lock_guard lk(mu_);
    if (run_open_) throw std::logic_error("RunWriter::begin_run: a run is already open");
    run_open_ = true;
    shape_ = {};
  }
  enqueue(std::move(info), false);
}

void RunWriter::end_run() {
  {
    std::lock_guard lk(mu_);
    if (!run_open_) throw std::logic_error("RunWriter::end_run: no run is open");
    run_open_ = false;
  }
  enqueue(detail::EndRun{utc_now_iso8601()}, false);
  flush();
}

void RunWriter::push(const PlantStateRow& row) { enqueue(row, true); }
void RunWriter::push(const MembershipRow& row) { enqueue(row, true); }
void RunWriter::push(const LocalControlRow& row) { enqueue(row, true); }
void RunWriter::push(const CommandRow& row) { enqueue(row, true); }
void RunWriter::push(PlantStateRow&& row) { enqueue(std::move(row), true); }
void RunWriter::push(MembershipRow&& row) { enqueue(std::move(row), true); }
void RunWriter::push(LocalControlRow&& row) { enqueue(std::move(row), true); }
void RunWriter::push(CommandRow&& row) { enqueue(std::move(row), true); }
void RunWriter::push(const ControllerConfigRow& row) { enqueue(row, true); }
void RunWriter::push(const EventRow& row) { enqueue(row, true); }

WriterStats RunWriter::flush() {
  std::unique_lock lk(mu_);
  const auto target = enqueued_;
  ++flush_waiters_;
  work_cv_.notify_one();  // do not sit out max_latency: someone is waiting
  done_cv_.wait(lk, [&] { return processed_ >= target; });
  --flush_waiters_;
  return stats_;
}

WriterStats RunWriter::stats() const {
  std::lock_guard lk(mu_);
  return stats_;
}

std::string RunWriter::last_error() const {
  std::lock_guard lk(mu_);
  return last_error_;
}

void RunWriter::run_loop() {
  std::vector<detail::Item> batch;
  std::unique_lock lk(mu_);
  for (;;) {
    work_cv_.wait(lk, [&] { return stop_ || !queue_.empty(); });
    if (queue_.empty()) break;  // stop_ and drained
    // Let a batch accumulate, but never hold a row longer than max_latency.
    const auto deadline = std::chrono::steady_clock::now() + options_.max_latency;
    work_cv_.wait_until(lk, deadline, [&] {
      return stop_ || flush_waiters_ > 0 || queue_.size() >= options_.batch_rows;
    });
    const std::size_t n = std::min(queue_.size(), options_.batch_rows);
    batch.clear();
    std::move(queue_.begin(), queue_.begin() + static_cast<std::ptrdiff_t>(n),
              std::back_inserter(batch));
    queue_.erase(queue_.begin(), queue_.begin() + static_cast<std::ptrdiff_t>(n));
    lk.unlock();
    write_batch(batch);  // SQLite work happens without the lock: producers never wait on disk
    lk.lock();
    processed_ += n;
    done_cv_.notify_all();
  }
  lk.unlock();
  if (in_run_) roll_back_run("the writer closed before the run ended");
}

void RunWriter::write_batch(std::vector<detail::Item>& batch) {
  if (options_.one_transaction) return write_in_run_transaction(batch);
  auto& s = *stmts_;
  std::uint64_t ok_rows = 0, failed = 0;
  std::string error;
  bool committed = false;
  try {
    s.begin.run();
    // One bad row (say a duplicate step) must not cost the rest of the batch.
    for (const auto& item : batch) {
      try {
        if (s.insert(item)) ++ok_rows;
      } catch (const std::exception& e) {
        if (item.index() > 1) ++failed;
        error = e.what();
      }
    }
    s.commit.run();
    committed = true;
  } catch (const std::exception& e) {
    try {
      s.rollback.run();
    } catch (const std::exception&) {  // no transaction left to roll back
    }
    failed += ok_rows;
    ok_rows = 0;
    error = std::string("batch not committed: ") + e.what();
  }

  std::lock_guard lk(mu_);
  stats_.rows_committed += ok_rows;
  stats_.rows_failed += failed;
  if (committed) ++stats_.batches;
  if (!error.empty()) last_error_ = error;
}

void RunWriter::write_in_run_transaction(std::vector<detail::Item>& batch) {
  auto& s = *stmts_;
  for (const auto& item : batch) {
    const bool ends = std::holds_alternative<detail::EndRun>(item);
    if (!in_run_) {
      s.begin.run();
      in_run_ = true;
      run_rows_ = 0;
      run_error_.clear();
    }
    if (item.index() > 1) ++run_rows_;  // a row, not the run's start or end
    if (run_error_.empty()) try {
        s.insert(item);
      } catch (const std::exception& e) {
        run_error_ = e.what();  // the first error: the run is rolled back at its end
      }
    if (!ends) continue;
    if (!run_error_.empty()) {
      roll_back_run(run_error_);
      continue;
    }
    s.commit.run();
    in_run_ = false;
    std::lock_guard lk(mu_);
    stats_.rows_committed += run_rows_;
    ++stats_.batches;
  }
}

void RunWriter::roll_back_run(const std::string& why) {
  try {
    stmts_->rollback.run();
  } catch (const std::exception&) {  // no transaction left to roll back
  }
  in_run_ = false;
  std::lock_guard lk(mu_);
  stats_.rows_failed += run_rows_;
  last_error_ = "run not stored (rolled back): " + why;
}

}  // namespace tsmpc::recording
