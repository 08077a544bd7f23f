#pragma once
/// \file anderson.hpp
/// Anderson acceleration (type II, Walker & Ni 2011) of a fixed-point iteration v <- v - step(v):
/// the next iterate combines the last m + 1 iterates and their steps by least squares. Used by the
/// SASC control iteration (eq. 46); its buffers are sized once.

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "sasc/settings.hpp"

namespace sasc {

class AndersonAccelerator {
 public:
  /// Buffers for iterates of n entries and a history of `depth` columns (0 <= depth <= kMaxAndersonDepth).
  void resize(Eigen::Index n, int depth);
  /// Forgets the history (a new run).
  void reset() noexcept;
  /// Forgets the history but keeps the last iterate (after an extrapolation too far).
  void restart() noexcept { count_ = head_ = used_ = 0; }
  /// `step` is the plain step at the iterate v (the plain iteration is v <- v - step); replaces it
  /// by the accelerated step and returns max |step|. Restarts (plain step) when the residual grew
  /// twofold or the mixing is not finite. Allocation-free.
  double mix(const Eigen::VectorXd& v, Eigen::VectorXd& step);
  /// Earlier iterates mixed into the last step (0: the plain step).
  int used() const noexcept { return used_; }
  void clear_used() noexcept { used_ = 0; }

 private:
  using SmallMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxAndersonDepth, kMaxAndersonDepth>;
  using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxAndersonDepth, 1>;
  int depth_ = 0;
  /// Columns of differences of iterates and of residuals (residual = -step), a ring of depth_ columns.
  Eigen::MatrixXd dv_, df_;
  Eigen::VectorXd v_prev_, f_prev_;
  SmallMat gram_;
  SmallVec rhs_, gamma_;
  Eigen::LDLT<SmallMat> ldlt_;
  int count_ = 0, head_ = 0, used_ = 0;
  bool has_prev_ = false;
};

}  // namespace sasc
