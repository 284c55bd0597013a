#include "tuning/report.hpp"

#include <cmath>
#include <fmt/format.h>

namespace tsmpc::tuning {
namespace {

YAML::Node seq(const Eigen::VectorXd& v) {
  YAML::Node n(YAML::NodeType::Sequence);
  for (Eigen::Index i = 0; i < v.size(); ++i) n.push_back(v[i]);
  n.SetStyle(YAML::EmitterStyle::Flow);
  return n;
}

YAML::Node rows(const Eigen::MatrixXd& M) {
  YAML::Node n(YAML::NodeType::Sequence);
  for (Eigen::Index i = 0; i < M.rows(); ++i) n.push_back(seq(M.row(i).transpose()));
  return n;
}



YAML::Node settings_yaml(const AnalyticalSettings& s) {
  YAML::Node st;
  st["np0"] = s.np0;
  st["nc0"] = s.nc0;
  st["lambda0"] = s.lambda0;
  st["input_scale"] = seq(s.input_scale);
  st["gamma_max"] = s.gamma_max;
  st["np_min"] = s.np_min;
  st["np_max"] = s.np_max;
  st["rho_tolerance"] = s.rho_tolerance;
  st["lambda_factor"] = s.lambda_factor;
  st["controllability_tolerance"] = s.controllability_tolerance;
  st["sdp_solver"] = "DSDP 5";
  st["sdp_gap_tolerance"] = s.sdp.gap_tolerance;
  st["sdp_accept_gap"] = s.sdp.accept_gap;
  return st;
}

// III-A of one region.
YAML::Node nc_yaml(const RegionResult& g) {
  YAML::Node a;
  a["np0"] = g.nc.np0;
  a["nc0"] = g.nc.nc0;
  a["lambda0"] = g.nc.lambda0;
  a["sigma"] = seq(g.nc.h0.sigma);
  a["p"] = seq(g.nc.h0.p);
  a["entropy"] = g.nc.h0.entropy;
  a["erank"] = g.nc.h0.erank;
  a["erank_per_input"] = g.nc.erank_per_input;
  a["nc_rounded"] = g.nc.nc_rounded;
  a["clamped"] = g.nc.clamped;
  a["nc"] = g.nc.nc;
  a["cond_h0"] = g.nc.cond_h0;
  a["cond_h"] = g.nc.cond_h;
  for (const auto& row : g.nc.sensitivity) {
    YAML::Node q;
    q["nc0"] = row.nc0;
    q["lambda0"] = row.lambda0;
    q["erank"] = row.erank;
    q["nc"] = row.nc;
    q.SetStyle(YAML::EmitterStyle::Flow);
    a["sensitivity"].push_back(q);
  }
  return a;
}

// III-B of one region.
YAML::Node np_yaml(const RegionResult& g) {
  YAML::Node b;
  YAML::Node sdp;
  sdp["gamma"] = g.np.lmi.gamma;
  sdp["gamma_closed_form"] = g.np.gamma_closed_form;
  sdp["achieved_norm"] = g.np.lmi.achieved_norm;
  sdp["lmi_max_eigenvalue"] = g.np.lmi.lmi_max_eigenvalue;
  sdp["iterations"] = g.np.lmi.iterations;
  sdp["stop_reason"] = g.np.lmi.stop_reason;
  sdp["solution_type"] = g.np.lmi.solution_type;
  sdp["relative_gap"] = g.np.lmi.relative_gap;
  sdp["K"] = rows(g.np.lmi.K);
  b["lmi"] = sdp;
  b["norm_condition_holds"] = g.np.norm_condition_holds;
  b["rho_lmi_gain"] = g.np.rho_lmi_gain;
  b["x_target"] = g.np.x_target;
  b["x_target_valid"] = g.np.x_target_valid;
  b["matched_terms"] = g.np.matched_terms;
  b["identification_found"] = g.np.identification_found;
  b["np_identified"] = g.np.np_identified;
  b["rho_identified"] = g.np.rho_identified;
  Eigen::VectorXd cn(static_cast<Eigen::Index>(g.np.candidates.size())), cx(cn.size()), cr(cn.size());
  for (std::size_t i = 0; i < g.np.candidates.size(); ++i) {
    cn[static_cast<Eigen::Index>(i)] = g.np.candidates[i].np;
    cx[static_cast<Eigen::Index>(i)] = g.np.candidates[i].x_np;
    cr[static_cast<Eigen::Index>(i)] = g.np.candidates[i].rho;
  }
  b["candidates"]["np"] = seq(cn);
  b["candidates"]["x_np"] = seq(cx);
  b["candidates"]["rho"] = seq(cr);
  b["rho_min"] = g.np.rho_min;
  b["np_rho_min"] = g.np.np_rho_min;
  b["np_fallback"] = g.np.np_fallback;
  b["np"] = g.np.np;
  b["rule"] = g.np.rule;
  b["reason"] = g.np.reason;
  return b;
}

YAML::Node region_yaml(const RegionResult& g) {
  YAML::Node n;
  n["region"] = g.region;
  YAML::Node th(YAML::NodeType::Sequence);
  for (Eigen::Index i = 0; i < g.premises.size(); ++i) th.push_back(g.premises[i]);
  th.SetStyle(YAML::EmitterStyle::Flow);
  n["premises"] = th;
  n["controllability_rank"] = g.controllability_rank;
  n["nc_step"] = nc_yaml(g);
  n["np_step"] = np_yaml(g);
  YAML::Node c;
  c["phitphi_diag"] = seq(g.lambda.phitphi_diag);
  c["lambda"] = seq(g.lambda.lambda);
  n["lambda_step"] = c;
  n["rho"] = g.rho;
  n["eigenvalue_moduli"] = seq(g.eigenvalues.cwiseAbs());
  n["step_ms"]["nc"] = g.ms_nc;
  n["step_ms"]["sdp"] = g.ms_sdp;
  n["step_ms"]["np"] = g.ms_np;
  n["step_ms"]["lambda"] = g.ms_lambda;
  return n;
}

}  // namespace

YAML::Node config_inputs(const control::SystemConfig& cfg) {
  YAML::Node n;
  n["config"] = cfg.source;
  n["Ts"] = cfg.scenario.Ts;
  n["scenario"] = cfg.scenario.name;
  const model::Model& m = *cfg.model;
  n["model"] = m.name();
  n["model_sha256"] = m.sha256();
  YAML::Node v;
  for (const auto& par : m.parameters()) v[par.name] = par.value;
  n["vehicle"] = v;
  YAML::Node p;
  for (const auto& z : m.premises()) {
    YAML::Node b(YAML::NodeType::Sequence);
    b.push_back(z.min);
    b.push_back(z.max);
    b.SetStyle(YAML::EmitterStyle::Flow);
    p[z.name] = b;
  }
  n["premises"] = p;
  n["output_weight"] = cfg.output_weight;
  return n;
}

YAML::Node analytical_extra(const control::SystemConfig& cfg, const AnalyticalResult& r) {
  YAML::Node in = config_inputs(cfg);
  in["settings"] = settings_yaml(r.settings);
  YAML::Node dg;
  dg["wall_time_s"] = r.wall_time_s;
  double max_rho = 0.0;
  for (const auto& g : r.regions) {
    max_rho = std::max(max_rho, g.rho);
    dg["regions"].push_back(region_yaml(g));
  }
  dg["max_rho"] = max_rho;
  dg["sdi_pct"] = 100.0 * (1.0 - max_rho);
  YAML::Node extra;
  extra["inputs"] = in;
  extra["diagnostics"] = dg;
  return extra;
}

YAML::Node pso_extra(const control::SystemConfig& cfg, const PsoResult& r) {
  const auto& s = r.settings;
  YAML::Node in = config_inputs(cfg);
  YAML::Node st;
  st["variant"] = "synchronous global-best PSO, constant inertia with Clerc-Kennedy constriction coefficients";
  st["population"] = s.population;
  st["iterations"] = s.iterations;
  st["seed"] = static_cast<unsigned long long>(s.seed);
  st["log10_min"] = s.log10_min;
  st["log10_max"] = s.log10_max;
  st["nc"] = s.nc;
  st["np"] = s.np;
  st["inertia"] = s.inertia;
  st["c1"] = s.c1;
  st["c2"] = s.c2;
  st["vmax_fraction"] = s.vmax_fraction;
  st["cost"] = "sum_i ITAE_i + energy_weight * sum_i CSE_i + failure_penalty * QP failures";
  st["energy_weight"] = s.cost.energy_weight;
  st["failure_penalty"] = s.cost.failure_penalty;
  in["settings"] = st;
  YAML::Node dg;
  dg["best_cost"] = r.best_cost;
  YAML::Node bd;
  Eigen::Vector3d itae(r.best_breakdown.itae[0], r.best_breakdown.itae[1], r.best_breakdown.itae[2]);
  Eigen::Vector3d cse(r.best_breakdown.cse[0], r.best_breakdown.cse[1], r.best_breakdown.cse[2]);
  bd["itae"] = seq(itae);
  bd["cse"] = seq(cse);
  bd["qp_failures"] = r.best_breakdown.qp_failures;
  dg["best_cost_breakdown"] = bd;
  dg["simulations"] = r.simulations;
  dg["threads"] = r.threads;
  dg["wall_time_s"] = r.wall_time_s;
  dg["best_log10_lambda"] = seq(r.best_log10);
  dg["history"] = seq(Eigen::Map<const Eigen::VectorXd>(r.history.data(), static_cast<Eigen::Index>(r.history.size())));
  YAML::Node extra;
  extra["inputs"] = in;
  extra["diagnostics"] = dg;
  return extra;
}

std::string explain(const AnalyticalResult& r) {
  std::string o;
  const auto& s = r.settings;
  o += fmt::format("Analytical tuning (paper sec. III), {} regions, {:.3f} ms\n", r.regions.size(), 1e3 * r.wall_time_s);
  std::string scale;
  for (Eigen::Index i = 0; i < s.input_scale.size(); ++i) scale += fmt::format("{}{:g}", i ? " " : "", s.input_scale[i]);
  o += fmt::format("settings: Np0={} Nc0={} lambda0={:g} input_scale=[{}] Np in [{}, {}] rho_tol={:g} gamma_max={:g} "
           "lambda_factor={:g}\n",
           s.np0, s.nc0, s.lambda0, s.input_scale.size() ? scale : std::string("1"),
           s.np_min > 0 ? std::to_string(s.np_min) : std::string("Nc+1"), s.np_max, s.rho_tolerance, s.gamma_max,
           s.lambda_factor);
  for (const auto& g : r.regions) {
    std::string z;
    for (Eigen::Index i = 0; i < g.premises.size(); ++i) z += fmt::format("{}{:g}", i ? ", " : "", g.premises[i]);
    o += fmt::format("\n=== region OA{}  premises ({})  controllability rank {} ===\n", g.region, z, g.controllability_rank);
    o += "III-A  Nc from the effective rank of H = (Phi'Phi + lambda0 I)^-1\n";
    o += fmt::format("  H at Np0={}, Nc0={}, lambda0={:g}: {} singular values\n", g.nc.np0, g.nc.nc0, g.nc.lambda0,
             static_cast<int>(g.nc.h0.sigma.size()));
    o += "    k   sigma_k        p_k\n";
    for (Eigen::Index k = 0; k < g.nc.h0.sigma.size(); ++k)
      o += fmt::format("  {:3d}   {:.6e}   {:.6f}\n", static_cast<int>(k + 1), g.nc.h0.sigma[k], g.nc.h0.p[k]);
    o += fmt::format("  entropy E = {:.6f} nats   erank = exp(E) = {:.4f}   erank/n_in = {:.4f}\n", g.nc.h0.entropy, g.nc.h0.erank,
             g.nc.erank_per_input);
    o += fmt::format("  Nc = round(erank/n_in) = {}{} -> Nc = {}   cond(H) at Nc0: {:.4e}   at Nc: {:.4e}\n", g.nc.nc_rounded,
             g.nc.clamped ? " (clamped to 1 <= Nc < Np0)" : "", g.nc.nc, g.nc.cond_h0, g.nc.cond_h);
    if (!g.nc.sensitivity.empty()) {
      o += "  dependence on the free parameters (at Np0):   Nc0   lambda0     erank   Nc\n";
      for (const auto& q : g.nc.sensitivity)
        o += fmt::format("                                             {:4d}   {:8.3g}  {:8.4f}  {:3d}\n", q.nc0, q.lambda0, q.erank, q.nc);
    }
    o += "III-B  Np: LMI (15)-(16), element-based identification, spectral radius\n";
    o += fmt::format("  SDP (DSDP): min gamma s.t. [[-gI, A-BK],[(A-BK)', -gI]] < 0 -> gamma = {:.9f} ({}, {} its, gap {:.1e})\n",
             g.np.lmi.gamma, g.np.lmi.stop_reason, g.np.lmi.iterations, g.np.lmi.relative_gap);
    o += fmt::format("  closed form ||(I - B B^+) A||_2 = {:.9f}   ||A - B K_opt||_2 = {:.9f}   LMI max eig = {:.3e}\n",
             g.np.gamma_closed_form, g.np.lmi.achieved_norm, g.np.lmi.lmi_max_eigenvalue);
    o += fmt::format("  gamma <= {:g} (eq. 15 sufficient condition): {}   rho(A - B K_opt) = {:.6f}\n", s.gamma_max,
             g.np.norm_condition_holds ? "holds" : "does NOT hold", g.np.rho_lmi_gain);
    o += fmt::format("  (Phi'Phi)^opt(0,0) implied by K_opt: {:.6g} ({}); matched terms of X_Np: {}\n", g.np.x_target,
             g.np.x_target_valid ? "valid" : "invalid", g.np.matched_terms);
    if (g.np.identification_found)
      o += fmt::format("  identified Np = {}, rho there = {:.6f}\n", g.np.np_identified, g.np.rho_identified);
    o += "     Np        X_Np          rho(A - B K_mpc)\n";
    for (const auto& c : g.np.candidates)
      o += fmt::format("   {:4d}   {:12.5e}   {:.6f}{}\n", c.np, c.x_np, c.rho,
               c.np == g.np.np ? "   <- chosen" : (c.np == g.np.np_rho_min ? "   <- least rho" : ""));
    o += fmt::format("  least rho {:.6f} at Np={}; smallest Np within {:.1e} of it: {}\n", g.np.rho_min, g.np.np_rho_min,
             s.rho_tolerance, g.np.np_fallback);
    o += fmt::format("  Np = {} by rule '{}': {}\n", g.np.np, g.np.rule, g.np.reason);
    o += fmt::format("III-C  lambda = {:g} * diag(Phi'Phi) at Nc={}, Np={}\n", s.lambda_factor, g.tuning.nc, g.tuning.np);
    o += "    move  input   diag(Phi'Phi)      lambda\n";
    const Eigen::Index nu = g.tuning.nc > 0 ? g.lambda.lambda.size() / g.tuning.nc : 1;
    for (Eigen::Index i = 0; i < g.lambda.lambda.size(); ++i)
      o += fmt::format("    {:4d}  {:5d}   {:13.6e}   {:13.6e}\n", static_cast<int>(i / nu + 1),
               static_cast<int>(i % nu + 1), g.lambda.phitphi_diag[i], g.lambda.lambda[i]);
    o += fmt::format("result OA{}: Nc={} Np={}  rho(A - B K_mpc) = {:.6f}  ({})\n", g.region, g.tuning.nc, g.tuning.np, g.rho,
             g.rho < 1.0 ? "Schur stable" : "NOT Schur stable");
    o += fmt::format("time: III-A {:.3f} ms, SDP {:.3f} ms, III-B rest {:.3f} ms, III-C {:.3f} ms\n", g.ms_nc, g.ms_sdp, g.ms_np,
             g.ms_lambda);
  }
  return o;
}

YAML::Node certificate_yaml(const CertifyResult& c) {
  YAML::Node n;
  n["certified"] = c.certified;
  n["verdict"] = c.verdict;
  n["condition"] = c.held >= 0 ? key_of(c.conditions[static_cast<std::size_t>(c.held)].condition) : "none";
  n["alpha"] = c.alpha;
  n["cond_p"] = c.held >= 0 ? c.conditions[static_cast<std::size_t>(c.held)].cond_p : std::nan("");
  n["max_rho_local"] = c.max_rho_local;
  n["max_rho_pairs"] = c.max_rho_pairs;
  n["max_rho_frozen"] = c.max_rho_frozen;
  n["simplex_grid"] = c.simplex_grid;
  n["scaling"] = seq(c.scaling);
  n["seconds"] = c.seconds;
  for (const auto& k : c.conditions) {
    YAML::Node q;
    q["condition"] = key_of(k.condition);
    q["holds"] = k.holds;
    q["alpha_lower_bound"] = k.alpha_lower_bound;
    q["alpha"] = k.alpha;
    q["cond_p"] = k.cond_p;
    q["cond_p_alpha"] = k.cond_p_alpha;
    q["lmi_min_eigenvalue"] = k.lmi_min_eigenvalue;
    q["sampled_contraction"] = k.sampled_contraction;
    q["stop_reason"] = k.stop_reason;
    q["solution_type"] = k.solution_type;
    q["relative_gap"] = k.relative_gap;
    q["margin_t"] = k.margin_t;
    q["solves"] = k.solves;
    q["iterations"] = k.iterations;
    q["seconds"] = k.seconds;
    if (!k.note.empty()) q["note"] = k.note;
    n["conditions"].push_back(q);
  }
  if (!c.certified) {
    YAML::Node ce;
    ce["found"] = c.counterexample.found;
    ce["growth_rate"] = c.counterexample.found ? c.counterexample.growth_rate : std::nan("");
    ce["best_rate"] = c.counterexample.best_rate;
    ce["sequences"] = c.counterexample.sequences;
    for (const auto& mu : c.counterexample.period) ce["period"].push_back(seq(mu));
    for (const auto& w : c.counterexample.premise_weights)
      if (w.size() > 0) ce["premise_weights"].push_back(seq(w));
    ce["longest"] = c.counterexample.longest;
    ce["frozen_points"] = c.counterexample.frozen_points;
    ce["periodic_points"] = c.counterexample.periodic_points;
    n["counterexample"] = ce;
  }
  return n;
}

}  // namespace tsmpc::tuning
