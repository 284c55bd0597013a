#pragma once
// Discrete local models and the prediction algebra of Wang (2009), the paper's ref. [4]:
// zero-order-hold discretisation, the augmented (embedded-integrator) model, the prediction
// matrices F and Phi (eq. 4, 12), the unconstrained gains K_mpc and K_y (eq. 10-11) and the
// closed loop A - B K_mpc (eq. 13-14). Set-up code: allocates, never runs in the real-time loop.
#include <Eigen/Dense>
#include <complex>

#include "control/ts_model.hpp"

namespace tsmpc::control {

/// Discrete-time model x(k+1) = Ad x(k) + Bd u(k), y = Cd x.
struct DiscreteModel {
  StateMat Ad;   ///< nx x nx
  InputMat Bd;   ///< nx x nu
  OutputMat Cd;  ///< ny x nx
  double Ts = 0.0;
};

/// Augmented model x_a = [dx_m; y]: A = [[Am, 0], [Cm Am, I]], B = [Bm; Cm Bm], C = [0, I].
struct AugmentedModel {
  Eigen::MatrixXd A;  ///< n_A x n_A, n_A = nx + ny
  Eigen::MatrixXd B;  ///< n_A x n_in
  Eigen::MatrixXd C;  ///< n_out x n_A
};

/// Zero-order hold by the matrix exponential of [[A, B], [0, 0]] Ts (exact for held inputs).
DiscreteModel discretize_zoh(const LinearModel& m, double Ts);

AugmentedModel augment(const DiscreteModel& d);

/// Y = F x_a + Phi dU over Np steps with Nc moves.
struct PredictionMatrices {
  Eigen::MatrixXd F;    ///< (n_out Np) x n_A: [CA; CA^2; ...; CA^Np]
  Eigen::MatrixXd Phi;  ///< (n_out Np) x (n_in Nc): block Toeplitz of C A^(i-j) B
  int np = 0;
  int nc = 0;
};

/// Throws std::invalid_argument unless 1 <= nc < np (the paper's constraint on the horizons).
PredictionMatrices prediction_matrices(const AugmentedModel& a, int np, int nc);

/// Rbar = diag(lambda), lambda of length n_in Nc.
Eigen::MatrixXd rbar(const Eigen::VectorXd& lambda);

/// Unconstrained receding-horizon law dU(k) = K_y y_des - K_mpc x_a(k), first move only.
struct UnconstrainedGains {
  Eigen::MatrixXd K_mpc;        ///< n_in x n_A, eq. (10)
  Eigen::MatrixXd K_y;          ///< n_in x n_out, eq. (11)
  Eigen::MatrixXd closed_loop;  ///< A - B K_mpc, eq. (13)
  Eigen::VectorXcd eigenvalues; ///< of the closed loop, eq. (14)
  double spectral_radius = 0.0;
};

UnconstrainedGains unconstrained_gains(const AugmentedModel& a, const PredictionMatrices& p,
                                       const Eigen::VectorXd& lambda);

/// Prediction of the physical state over the horizon, for the state constraints:
/// X = [x_m(k+1); ...; x_m(k+Np)] = 1 (x) x_m(k) + Sx dx_m(k) + Su dU.
struct StatePrediction {
  Eigen::MatrixXd Sx;  ///< (n_x Np) x n_x, block l: sum_{i=1..l} Am^i
  Eigen::MatrixXd Su;  ///< (n_x Np) x (n_in Nc), block (l, j): sum_{p=0..l-1-j} Am^p Bm
};

StatePrediction state_prediction(const DiscreteModel& d, int np, int nc);

}  // namespace tsmpc::control
