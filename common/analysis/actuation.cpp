// The recording is what happened: every u(k-1) the plant reports having applied (plant_state(k)
// u_prev) is checked against the recorded command(k-1), or, where the plant recorded that u(k-1)
// missed its period (a deadline_miss event of the plant at step k-1), against what it documents
// it holds instead: the newest command it had received, i.e. a recorded command of an earlier
// step (possibly a late one), or the u it applied before (u_prev of plant_state(k-1)).
#include "analysis/analysis.hpp"

#include <set>

namespace tsmpc::analysis {

ActuationCheck check_actuation(const recording::RunReader& reader, const std::string& run_id) {
  ActuationCheck out;
  const auto states = reader.plant_state(run_id);
  const auto commands = reader.commands(run_id);
  std::map<std::int64_t, std::vector<double>> cmd;
  for (const auto& c : commands) cmd.emplace(c.step, c.u);  // the first row of a step (there is one)
  std::set<std::int64_t> held;  // steps whose command missed its period, by the plant's word
  for (const auto& e : reader.events(run_id))
    if (e.kind == "deadline_miss" && e.source == "plant") held.insert(e.step);
  std::map<std::int64_t, std::vector<double>> applied;  // step k -> u_prev of plant_state(k)
  for (const auto& s : states) applied.emplace(s.step, s.u_prev);

  for (const auto& [k, u_prev] : applied) {
    if (k == 0) continue;  // u(-1) is the scenario's initial input, not a command
    ++out.checked;
    const auto c = cmd.find(k - 1);
    if (c != cmd.end() && c->second == u_prev) continue;
    if (held.count(k - 1)) {
      bool documented = false;
      if (const auto before = applied.find(k - 1); before != applied.end() && before->second == u_prev) documented = true;
      for (auto it = cmd.begin(); !documented && it != cmd.end() && it->first < k - 1; ++it)
        documented = it->second == u_prev;
      if (documented) {
        ++out.holds;
        continue;
      }
    }
    ActuationMismatch m;
    m.step = k - 1;
    m.applied = u_prev;
    if (c != cmd.end()) m.recorded = c->second;
    m.why = c == cmd.end() ? (held.count(k - 1) ? "no command recorded; the plant's hold matches no earlier command"
                                                 : "no command recorded and no hold recorded by the plant")
                           : held.count(k - 1) ? "neither the recorded command nor a command the plant could hold"
                                               : "differs from the recorded command";
    out.mismatches.push_back(m);
  }
  return out;
}

}  // namespace tsmpc::analysis
