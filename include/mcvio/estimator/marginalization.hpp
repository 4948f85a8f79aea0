#pragma once
// Marginalization of sliding-window variables into a Gaussian prior on the ones that stay
// (Schur complement of the linearised factors that touch them).
//
// Linearisation-point policy: the prior is a linear function of the kept variables'
// tangent-space offset from their values at marginalization time, r = r0 + J (x [-] x0):
// its Jacobian J stays fixed (first-estimate Jacobians for the prior), while the factors
// that remain in the window are relinearised at every iteration. Robust losses enter with
// their first-order weight sqrt(rho'), as in an iteratively reweighted step.
#include <ceres/ceres.h>

#include <Eigen/Core>
#include <map>
#include <memory>
#include <set>
#include <vector>

namespace mcvio {

class Marginalizer {
 public:
  /// The manifold of a parameter block (none: Euclidean). Must outlive the prior factor.
  void setManifold(double* block, int ambient_size, const ceres::Manifold* manifold);
  /// A factor to take into account (ownership stays with the caller).
  void addResidual(const ceres::CostFunction* cost, const ceres::LossFunction* loss, std::vector<double*> blocks);
  /// Eliminates `drop` (all factors added must touch it or the kept blocks). Afterwards the
  /// prior is over keptBlocks(): the kept blocks in the order they were first named (by
  /// setManifold or addResidual).
  void marginalize(const std::set<double*>& drop);

  const std::vector<double*>& keptBlocks() const { return kept_; }
  /// The prior's information matrix and gradient in the kept blocks' tangent spaces.
  const Eigen::MatrixXd& information() const { return H_; }
  const Eigen::VectorXd& gradient() const { return b_; }
  /// A cost function over keptBlocks() (ambient sizes), owned by the caller.
  ceres::CostFunction* makePriorFactor() const;

 private:
  struct Block {
    int ambient = 0, tangent = 0;
    const ceres::Manifold* manifold = nullptr;
  };
  struct Residual {
    const ceres::CostFunction* cost;
    const ceres::LossFunction* loss;
    std::vector<double*> blocks;
  };
  std::map<double*, Block> blocks_;  // looked up by address
  // The blocks in the order they were first named: the prior's layout, so that its sums do not
  // follow the heap's addresses (which differ from run to run).
  std::vector<double*> order_;
  std::vector<Residual> residuals_;
  std::vector<double*> kept_;
  std::vector<std::vector<double>> x0_;
  Eigen::MatrixXd H_, J_;
  Eigen::VectorXd b_, r0_;

  friend class PriorFactor;
};

}  // namespace mcvio
