#pragma once
// Checks of recorded runs shared by the system-level suites: a complete default run, and two
// recordings of one scenario equal to the last bit.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <string>
#include <tuple>

#include "recording/run_db.hpp"

namespace tsmpc::test {

// The run recorded every one of `steps` lockstep steps: states, memberships, the four regions'
// local controls, full commands, the four controllers' configurations, one start and one stop.
inline void check_complete(const tsmpc::recording::RunReader& r, const std::string& run, std::size_t steps) {
  auto info = r.find_run(run);
  ASSERT_TRUE(info);
  EXPECT_TRUE(info->complete);
  EXPECT_EQ(info->mode, "lockstep");
  const auto st = r.plant_state(run);
  ASSERT_EQ(st.size(), steps);
  for (std::size_t k = 0; k < steps; ++k) EXPECT_EQ(st[k].step, static_cast<int64_t>(k));
  const auto mem = r.membership(run);
  ASSERT_EQ(mem.size(), steps);
  ASSERT_GT(steps, 0u);
  // One local control per region (the model's vertices, the memberships' count) and step, every
  // region in every command, one controller per region.
  const std::size_t regions = mem.front().mu.size();
  EXPECT_EQ(r.local_control(run).size(), regions * steps);
  const auto cmds = r.commands(run);
  ASSERT_EQ(cmds.size(), steps);
  const auto all = regions >= 64 ? ~uint64_t{0} : (uint64_t{1} << regions) - 1;
  for (const auto& c : cmds) {
    EXPECT_EQ(static_cast<uint64_t>(c.regions_mask), all);
    EXPECT_FALSE(c.degraded);
  }
  EXPECT_EQ(r.controller_configs(run).size(), regions);
  int starts = 0, stops = 0;
  for (const auto& e : r.events(run)) {
    starts += e.kind == "start";
    stops += e.kind == "stop";
  }
  EXPECT_EQ(starts, 1);
  EXPECT_EQ(stops, 1);
}

// Bit for bit (std::array or std::vector of doubles, the same number of them): -0.0 differs from
// 0.0, and a NaN equals the same NaN.
template <class A, class B>
bool same_bits(const A& a, const B& b) {
  return std::size(a) == std::size(b) && std::memcmp(std::data(a), std::data(b), sizeof(double) * std::size(a)) == 0;
}
inline bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Two recordings of one scenario are the same run to the last bit: every plant state, membership,
// local control (but its solve time) and command, and the controllers' announced configurations.
inline void expect_same_recording(const tsmpc::recording::RunReader& a, const std::string& run_a,
                                  const tsmpc::recording::RunReader& b, const std::string& run_b) {
  const auto sa = a.plant_state(run_a), sb = b.plant_state(run_b);
  ASSERT_EQ(sa.size(), sb.size());
  for (std::size_t k = 0; k < sa.size(); ++k) {
    ASSERT_EQ(sa[k].step, sb[k].step);
    ASSERT_TRUE(same_bits(sa[k].t, sb[k].t) && same_bits(sa[k].x, sb[k].x) && same_bits(sa[k].u_prev, sb[k].u_prev) &&
                same_bits(sa[k].ydes, sb[k].ydes) && same_bits(sa[k].x_true, sb[k].x_true) &&
                same_bits(sa[k].disturbance, sb[k].disturbance))
        << "plant state of step " << sa[k].step;
  }
  const auto ma = a.membership(run_a), mb = b.membership(run_b);
  ASSERT_EQ(ma.size(), mb.size());
  for (std::size_t k = 0; k < ma.size(); ++k)
    ASSERT_TRUE(ma[k].step == mb[k].step && same_bits(ma[k].theta, mb[k].theta) &&
                same_bits(ma[k].mu, mb[k].mu) && ma[k].outside == mb[k].outside)
        << "membership of step " << ma[k].step;
  const auto la = a.local_control(run_a), lb = b.local_control(run_b);
  ASSERT_EQ(la.size(), lb.size());
  for (std::size_t k = 0; k < la.size(); ++k)
    ASSERT_TRUE(la[k].step == lb[k].step && la[k].region == lb[k].region && la[k].controller_id == lb[k].controller_id &&
                same_bits(la[k].u, lb[k].u) && same_bits(la[k].du, lb[k].du) && la[k].status == lb[k].status &&
                la[k].iterations == lb[k].iterations)
        << "local control of step " << la[k].step << " region " << la[k].region;
  const auto ca = a.commands(run_a), cb = b.commands(run_b);
  ASSERT_EQ(ca.size(), cb.size());
  for (std::size_t k = 0; k < ca.size(); ++k)
    ASSERT_TRUE(ca[k].step == cb[k].step && same_bits(ca[k].u, cb[k].u) && ca[k].regions_mask == cb[k].regions_mask &&
                ca[k].degraded == cb[k].degraded)
        << "command of step " << ca[k].step;
  // The step a configuration was received at depends on timing: compared by region and id.
  auto ka = a.controller_configs(run_a), kb = b.controller_configs(run_b);
  const auto by_id = [](const auto& x, const auto& y) {
    return std::tie(x.region, x.controller_id) < std::tie(y.region, y.controller_id);
  };
  std::sort(ka.begin(), ka.end(), by_id);
  std::sort(kb.begin(), kb.end(), by_id);
  ASSERT_EQ(ka.size(), kb.size());
  for (std::size_t k = 0; k < ka.size(); ++k)
    EXPECT_TRUE(ka[k].region == kb[k].region && ka[k].controller_id == kb[k].controller_id && ka[k].method == kb[k].method &&
                ka[k].nc == kb[k].nc && ka[k].np == kb[k].np && ka[k].lambda_json == kb[k].lambda_json &&
                ka[k].strength == kb[k].strength)
        << "controller configuration " << k;
}

}  // namespace tsmpc::test
