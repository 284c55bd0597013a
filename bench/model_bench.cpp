// What a plant described by a model file costs against the hand-written one, on the quad-tilt-wing
// (deploy/models/qtw.yaml against qtw::attitude_rhs of tests/support/qtw_reference, eq. 23), all
// measured in this run:
//  rhs     one evaluation of dx/dt = f(x, u) at the default run's own states and commands;
//  sample  one sample of the default run integrated by CVODE (the plant's whole cost per step:
//          the same integrator and tolerances, only the right-hand side differs), with the number
//          of right-hand-side evaluations CVODE made per sample;
//  loop    one step of the in-process closed loop (run_closed_loop), the denominator of what the
//          plant's difference would cost the loop.
// A and B are interleaved batch by batch, so a busy machine slows both alike; medians and p99
// (nearest rank) of the per-batch means, and the ratios of the medians.
//   model_bench [SYSTEM.yaml] [MODEL.yaml] [BATCHES]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "control/closed_loop.hpp"
#include "control/cvode_session.hpp"
#include "metrics/indexes.hpp"
#include "model/model_file.hpp"
#include "qtw_reference.hpp"

using namespace tsmpc;
using Clock = std::chrono::steady_clock;

namespace {

struct Point {
  qtw::Vec6 x;
  qtw::Vec3 u;
};

// The two right-hand sides as CVODE calls them, counting their calls.
struct Hand {
  qtw::VehicleParams p;
  qtw::Vec3 u;
  long calls = 0;
  static int rhs(double, N_Vector y, N_Vector ydot, void* self) {
    auto* h = static_cast<Hand*>(self);
    ++h->calls;
    Eigen::Map<qtw::Vec6>(N_VGetArrayPointer(ydot)) =
        qtw::attitude_rhs(h->p, Eigen::Map<const qtw::Vec6>(N_VGetArrayPointer(y)), h->u);
    return 0;
  }
};
struct FromFile {
  const model::Model* m;
  Eigen::VectorXd u;
  long calls = 0;
  static int rhs(double, N_Vector y, N_Vector ydot, void* self) {
    auto* f = static_cast<FromFile*>(self);
    ++f->calls;
    const Eigen::Index n = N_VGetLength(y);
    Eigen::Map<Eigen::VectorXd> dx(N_VGetArrayPointer(ydot), n);
    f->m->rhs(Eigen::Map<const Eigen::VectorXd>(N_VGetArrayPointer(y), n), f->u, dx);
    return 0;
  }
};

double ns_since(Clock::time_point t0, std::size_t n) {
  return std::chrono::duration<double, std::nano>(Clock::now() - t0).count() / static_cast<double>(n);
}

void row(const char* what, const std::vector<double>& v, const char* unit) {
  const auto s = metrics::summarize(v);
  std::printf("  %-44s median %9.1f %s  p99 %9.1f %s\n", what, s.median, unit, s.p99, unit);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string system = argc > 1 ? argv[1] : TSMPC_SOURCE_DIR "/deploy/config/paper-step.yaml";
  const std::string model_file = argc > 2 ? argv[2] : TSMPC_SOURCE_DIR "/deploy/models/qtw.yaml";
  const int batches = argc > 3 ? std::atoi(argv[3]) : 101;
  if (batches < 1) {
    std::fprintf(stderr, "model_bench: error: BATCHES must be at least 1, got '%s'\n", argv[3]);
    return 2;
  }
  const control::SystemConfig cfg = control::load_system_config(system);
  const model::Model m = model::load_model(model_file);
  qtw::VehicleParams vehicle;  // the hand-written model's constants, the model file's values
  vehicle.Ixx = m.parameter("Ixx");
  vehicle.Iyy = m.parameter("Iyy");
  vehicle.Izz = m.parameter("Izz");

  // The default run, in-process: its states and commands are the points, its time the loop's.
  std::vector<double> loop_ns;
  control::ClosedLoopResult run;
  auto controllers = control::make_controllers(cfg, cfg.tuning);
  for (int b = 0; b < std::max(5, batches / 10); ++b) {
    const auto t0 = Clock::now();
    run = control::run_closed_loop(cfg, controllers);
    loop_ns.push_back(ns_since(t0, run.steps.size()));
  }
  std::vector<Point> points;
  if (cfg.model->nx() != 6 || cfg.model->nu() != 3 || m.nx() != 6 || m.nu() != 3) {
    std::fprintf(stderr, "model_bench: error: the hand-written model has 6 states and 3 inputs; '%s' has %d and %d, '%s' %d and %d\n",
                 system.c_str(), cfg.model->nx(), cfg.model->nu(), model_file.c_str(), m.nx(), m.nu());
    return 2;
  }
  for (const auto& s : run.steps) points.push_back({s.x_true, s.blend.u});

  std::vector<double> hand_ns, file_ns;
  volatile double sink = 0.0;
  Eigen::VectorXd x(6), u(3), dx(6);
  constexpr int kRepeat = 200;
  for (int b = 0; b < batches; ++b) {
    auto t0 = Clock::now();
    for (int r = 0; r < kRepeat; ++r)
      for (const auto& p : points) sink = sink + qtw::attitude_rhs(vehicle, p.x, p.u)[1];
    hand_ns.push_back(ns_since(t0, kRepeat * points.size()));
    t0 = Clock::now();
    for (int r = 0; r < kRepeat; ++r)
      for (const auto& p : points) {
        x = p.x;
        u = p.u;
        m.rhs(x, u, dx);
        sink = sink + dx[1];
      }
    file_ns.push_back(ns_since(t0, kRepeat * points.size()));
  }

  Hand hand{vehicle, {}, 0};
  FromFile file{&m, Eigen::VectorXd(3), 0};
  control::detail::CvodeSession hs(6, Hand::rhs, &hand, cfg.integrator);
  control::detail::CvodeSession fs(6, FromFile::rhs, &file, cfg.integrator);
  std::vector<double> hand_sample_ns, file_sample_ns;
  double worst = 0.0;
  for (int b = 0; b < batches; ++b) {
    auto t0 = Clock::now();
    for (const auto& p : points) {
      qtw::Vec6 y = p.x;
      hand.u = p.u;
      hs.integrate(y.data(), cfg.scenario.Ts);
      sink = sink + y[0];
    }
    hand_sample_ns.push_back(ns_since(t0, points.size()));
    t0 = Clock::now();
    for (const auto& p : points) {
      qtw::Vec6 y = p.x;
      file.u = p.u;
      fs.integrate(y.data(), cfg.scenario.Ts);
      sink = sink + y[0];
    }
    file_sample_ns.push_back(ns_since(t0, points.size()));
  }
  for (const auto& p : points) {  // the two plants' next states, for the record
    qtw::Vec6 a = p.x, c = p.x;
    hand.u = p.u;
    file.u = p.u;
    hs.integrate(a.data(), cfg.scenario.Ts);
    fs.integrate(c.data(), cfg.scenario.Ts);
    worst = std::max(worst, ((a - c).array().abs() / a.array().abs().max(1.0)).maxCoeff());
  }

  const auto med = [](const std::vector<double>& v) { return metrics::summarize(v).median; };
  std::printf("model bench: '%s' (%d states, %d inputs) against the hand-written model, %zu points of '%s', %d batches\n",
              m.name().c_str(), m.nx(), m.nu(), points.size(), cfg.scenario.name.c_str(), batches);
  row("rhs, hand-written (qtw::attitude_rhs)", hand_ns, "ns");
  row("rhs, model file (model::Model::rhs)", file_ns, "ns");
  row("CVODE sample, hand-written", hand_sample_ns, "ns");
  row("CVODE sample, model file", file_sample_ns, "ns");
  row("closed-loop step, in-process", loop_ns, "ns");
  const double per_sample = static_cast<double>(hand.calls) / static_cast<double>((batches + 1) * points.size());
  std::printf("ratios (medians): rhs model file / hand-written %.2f; CVODE sample %.2f\n", med(file_ns) / med(hand_ns),
              med(file_sample_ns) / med(hand_sample_ns));
  std::printf("CVODE: %.1f rhs evaluations per sample; the model file's plant adds %.1f%% to a closed-loop step\n",
              per_sample, 100.0 * (med(file_sample_ns) - med(hand_sample_ns)) / med(loop_ns));
  std::printf("largest difference of the next state, relative to max(1, |x|): %.3g (%s)\n", worst,
              file.calls == hand.calls ? "same number of rhs evaluations" : "CVODE took other steps");
  return sink == 12345.678 ? 1 : 0;
}
