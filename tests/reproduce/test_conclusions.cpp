// The reproduction report's conclusions (tools/tsmpc-reproduce/conclusions.hpp): each one's
// branches, chosen by the numbers, and the numbers quoted next to the statement.
#include <gtest/gtest.h>

#include <cmath>

#include "conclusions.hpp"

namespace tsmpc::reproduce {
namespace {

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// The shape of the default vehicle's run (docs/reproduction.md).
Facts paper_step() {
  Facts f;
  f.speed = {0, 6};
  f.energy = {9, 9};
  f.energy_ratio_min = 5.08;
  f.energy_ratio_max = 436;
  f.ov_ana = {8.485, 18.33, 10};
  f.ov_pso = {0.6758, 0.1, 0};
  f.unsettled_ana = 2;
  f.sdi_ana = 3.018;
  f.sdi_pso = 17.79;
  f.paper_sdi = {{{1.7764, 1.1102}, {3.1086, 3.1086}, {1.9984, 1.2273}}};
  f.lambda_ana_min = 1.77e4;
  f.lambda_ana_max = 3.042e5;
  f.lambda_pso_min = 0.001;
  f.lambda_pso_max = 957.1;
  f.lambda_paper_min = 0.0024;
  f.lambda_paper_max = 1.022;
  f.gamma = {1.6158, 1.6158, 1.6158, 1.6158};
  f.np_rule = "least-rho fallback";
  f.np = 27;
  f.np_max = 60;
  f.rho = 0.978462;
  f.x_target = 3.982e9;
  f.x_np_max = 1e6;
  return f;
}

TEST(Conclusions, Majority) {
  EXPECT_EQ(majority({0, 0}), Majority::none);
  EXPECT_EQ(majority({4, 6}), Majority::most);
  EXPECT_EQ(majority({3, 6}), Majority::half);
  EXPECT_EQ(majority({2, 6}), Majority::few);
}

TEST(Conclusions, SpeedFollowsTheSpeedRowsAndQuotesDampingAndSettling) {
  Facts f = paper_step();
  std::string s = speed_conclusion(f);
  EXPECT_TRUE(has(s, "**not** reproduced on our plant (0 of 6 rows)")) << s;
  EXPECT_TRUE(has(s, "the less damped one (SDI 3.018 % against 17.79 % for PSO)")) << s;
  EXPECT_TRUE(has(s, "on 2 of 3 outputs (ST n/a)")) << s;
  f.sdi_ana = 20;
  f.unsettled_ana = 0;
  s = speed_conclusion(f);
  EXPECT_TRUE(has(s, "not the less damped one (SDI 20 % against 17.79 % for PSO)")) << s;
  EXPECT_TRUE(has(s, "settles within the run on every output")) << s;
  f.speed = {5, 6};
  EXPECT_EQ(speed_conclusion(f), "The speed claim is reproduced in most rows (5 of 6). ");
  f.speed = {3, 6};
  EXPECT_EQ(speed_conclusion(f), "The speed claim is reproduced in half of the rows (3 of 6). ");
}

TEST(Conclusions, EnergyFollowsTheEnergyRows) {
  Facts f = paper_step();
  std::string s = energy_conclusion(f);
  EXPECT_TRUE(has(s, "**is** reproduced (9 of 9 rows): the analytical tuning moves the inputs less")) << s;
  EXPECT_TRUE(has(s, "5.08 to 436 times the analytical ones")) << s;
  f.energy_ratio_min = 0.5;  // PSO below the analytical tuning on some row: not "less on every row"
  s = energy_conclusion(f);
  EXPECT_FALSE(has(s, "less on every")) << s;
  f.energy = {2, 9};
  s = energy_conclusion(f);
  EXPECT_TRUE(has(s, "not reproduced in most rows (2 of 9; PSO's VARU")) << s;
}

TEST(Conclusions, OvershootReversedReproducedOrMixed) {
  Facts f = paper_step();
  std::string s = overshoot_conclusion(f);
  EXPECT_TRUE(has(s, "overshoots 8.485-18.33 % against 0-0.6758 % for PSO")) << s;
  EXPECT_TRUE(has(s, "is reversed here (more on 3 of 3 outputs)")) << s;
  f.ov_ana = {0, 0, 0};
  f.ov_pso = {1, 2, 3};
  s = overshoot_conclusion(f);
  EXPECT_TRUE(has(s, "is reproduced here (less on 3 of 3 outputs)")) << s;
  f.ov_ana = {0, 5, 1};
  f.ov_pso = {1, 2, 1};
  s = overshoot_conclusion(f);
  EXPECT_TRUE(has(s, "neither reproduced nor reversed here (less on 1 of 3, more on 1 of 3 outputs)")) << s;
}

TEST(Conclusions, StaticErrorSaysWhetherTheRunConverged) {
  Facts f = paper_step();
  EXPECT_TRUE(has(static_error_conclusion(f), "has not settled on 2 of 3 outputs"));
  f.unsettled_ana = 0;
  EXPECT_TRUE(has(static_error_conclusion(f), "settles within the run on every output"));
}

TEST(Conclusions, SdiComparesHereAndInThePaper) {
  Facts f = paper_step();
  std::string s = sdi_conclusion(f);
  EXPECT_TRUE(has(s, "here the analytical tuning has the smaller stability degree (SDI 3.018 % against 17.79 %")) << s;
  EXPECT_TRUE(has(s, "in the paper its SDI is smaller on y1, y3, equal on y2 (an SDI row the paper prints equal")) << s;
  f.sdi_ana = 30;
  s = sdi_conclusion(f);
  EXPECT_TRUE(has(s, "has the larger stability degree (SDI 30 % against 17.79 %")) << s;
}

TEST(Conclusions, LambdaAgainstPsosRange) {
  Facts f = paper_step();
  std::string s = lambda_conclusion(f);
  EXPECT_TRUE(has(s, "(0.0024-1.022) lie inside the range PSO finds here (0.001-957.1)")) << s;
  EXPECT_TRUE(has(s, "ours, at λ 1.77e+04-3.042e+05, lie above PSO's whole range")) << s;
  EXPECT_TRUE(has(s, "the slower one (0 of 6 speed rows")) << s;
  f.lambda_pso_min = 0.1;  // the paper's smallest λ below PSO's
  f.lambda_ana_min = 1;
  f.lambda_ana_max = 10;
  f.speed = {6, 6};
  s = lambda_conclusion(f);
  EXPECT_TRUE(has(s, "lie partly inside the range")) << s;
  EXPECT_FALSE(has(s, "values PSO also finds")) << s;
  EXPECT_TRUE(has(s, "at λ 1-10, lie within or across PSO's range")) << s;
  EXPECT_TRUE(has(s, "the faster one (6 of 6")) << s;
  f.lambda_pso_min = 2;
  f.lambda_pso_max = 3;
  EXPECT_TRUE(has(lambda_conclusion(f), "lie outside the range PSO finds here (2-3)"));
}

TEST(Conclusions, GammaBoundAndTheRuleThatChoseNp) {
  Facts f = paper_step();
  std::string s = gamma_conclusion(f);
  EXPECT_TRUE(has(s, "does not hold on our model")) << s;
  EXPECT_TRUE(has(s, "is 1.6158 > 1 on all 4 regions, so the condition is never satisfied")) << s;
  EXPECT_TRUE(has(s, "has no solution on any region; Np comes from the documented least-ρ fallback")) << s;
  EXPECT_TRUE(has(s, "OA1: x_target 3.982e+09, X_60 1e+06; least-rho fallback: Np 27, ρ 0.978462")) << s;
  f.gamma = {0.9, 1.2, 0.95, 1.4};
  f.np_found = 2;
  f.np_identified = 2;
  s = gamma_conclusion(f);
  EXPECT_TRUE(has(s, "holds on 2 of 4 regions")) << s;
  EXPECT_TRUE(has(s, "is 0.9000 to 1.4000, above 1 on 2 of 4 regions")) << s;
  EXPECT_TRUE(has(s, "decides Np on 2 of 4 regions")) << s;
  f.np_identified = 0;
  EXPECT_TRUE(has(gamma_conclusion(f), "has a solution on 2 of 4 regions but a Schur-stable one on none"));
}

TEST(Conclusions, OverallFollowsEnergySpeedAndSdi) {
  Facts f = paper_step();
  std::string s = overall_conclusion(f);
  EXPECT_TRUE(has(s, "uses less control energy (9 of 9 energy rows), at the price of a slower response (0 of 6")) << s;
  EXPECT_TRUE(has(s, "with a smaller stability degree (SDI 3.018 % against 17.79 % for PSO)")) << s;
  f.energy = {1, 9};
  f.speed = {6, 6};
  f.sdi_ana = 17.79;
  s = overall_conclusion(f);
  EXPECT_TRUE(has(s, "does not use less control energy in most rows (1 of 9 energy rows), and is faster too")) << s;
  EXPECT_TRUE(has(s, "with a stability degree not below PSO's")) << s;
  f.speed = {3, 6};
  EXPECT_TRUE(has(overall_conclusion(f), "and is faster in half of the speed rows (3 of 6)"));
  f.speed = {0, 0};
  s = overall_conclusion(f);
  EXPECT_TRUE(has(s, "energy rows) (no speed row could be compared), with")) << s;
}

}  // namespace
}  // namespace tsmpc::reproduce
