#pragma once
/// \file box_qp.hpp
/// The small box-constrained QP of box-DDP's backward pass (Tassa, Mansard & Todorov 2014;
/// crocoddyl's BoxQP): min_z 0.5 z'Hz + q'z subject to lo <= z <= hi, by projected Newton
/// (Bertsekas 1982). Written for the fixed-size control types (no allocation); a run-time-sized
/// type works too, allocating its temporaries.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace sasc {

/// Projected-Newton iterations of solve_box_qp (each a Cholesky factor of the free block and a
/// projected line search). Once the clamped set is the optimum's, one full Newton step ends it,
/// so a handful suffice for the few inputs a plant has.
inline constexpr int kBoxQpMaxIter = 50;

/// The free / clamped split of a box QP's solution and the factor the gains need.
template <class Vec, class Mat>
struct BoxQpFace {
  /// 1 for an entry that is free at the solution, 0 for one clamped at a bound with the gradient
  /// pushing out of the box (z = lo and g > 0, or z = hi and g < 0, g = q + Hz).
  Vec free;
  /// H with the clamped rows and columns replaced by those of the identity: its factor solves
  /// the free block, H_FF^-1, and leaves the clamped entries as they are.
  Mat H_free;
  Eigen::LLT<Mat> llt;
};

/// Solves min 0.5 z'Hz + q'z, lo <= z <= hi (lo <= hi; infinite entries are no bound), from the
/// warm start z (clamped into the box first); z is the solution on return, `face` its free set
/// and the factor of its free block. Returns false when a free block is not positive definite
/// (the caller raises the regularisation). Stops when a full Newton step on the free set moved
/// nothing onto a bound and the set stayed the same (z is then that face's exact minimiser, and
/// the multipliers' signs hold by construction of the set), when the free gradient is zero, when
/// the projected line search finds no decrease (rounding), or after kBoxQpMaxIter iterations.
template <class Vec, class Mat>
bool solve_box_qp(const Mat& H, const Vec& q, const Vec& lo, const Vec& hi, Vec& z, BoxQpFace<Vec, Mat>& face) {
  const Eigen::Index n = q.size();
  z = z.cwiseMax(lo).cwiseMin(hi);
  Vec g = q, dz = q, zc = q, free_prev = q;
  face.free.resize(n);
  bool full_step = false;  // the last step was a whole, unprojected Newton step
  for (int it = 0;; ++it) {
    g = q;
    g.noalias() += H * z;
    free_prev = face.free;
    for (Eigen::Index i = 0; i < n; ++i) {
      const bool clamped = (z(i) <= lo(i) && g(i) > 0.0) || (z(i) >= hi(i) && g(i) < 0.0);
      face.free(i) = clamped ? 0.0 : 1.0;
    }
    face.H_free = H;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (face.free(i) != 0.0) continue;
      face.H_free.row(i).setZero();
      face.H_free.col(i).setZero();
      face.H_free(i, i) = 1.0;
    }
    face.llt.compute(face.H_free);
    if (face.llt.info() != Eigen::Success) return false;
    const bool same_face = it > 0 && face.free == free_prev;
    dz = -face.free.cwiseProduct(g);  // the free gradient, negated
    if ((full_step && same_face) || dz.cwiseAbs().maxCoeff() == 0.0 || it == kBoxQpMaxIter) return true;
    face.llt.solveInPlace(dz);  // the Newton step on the free set; 0 on the clamped entries
    const double f0 = 0.5 * z.dot(H * z) + q.dot(z);
    bool accepted = false;
    double step = 1.0;
    for (int ls = 0; ls < 30 && !accepted; ++ls, step *= 0.5) {
      zc = (z + step * dz).cwiseMax(lo).cwiseMin(hi);
      const double fc = 0.5 * zc.dot(H * zc) + q.dot(zc);
      if (fc < f0 + 1e-4 * g.dot(zc - z)) {
        accepted = true;
        full_step = step == 1.0 && zc == z + dz;
      }
    }
    if (!accepted) return true;  // no decrease left at this precision: z and its face stand
    z = zc;
  }
}

}  // namespace sasc
