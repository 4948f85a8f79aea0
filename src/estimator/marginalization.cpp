#include "mcvio/estimator/marginalization.hpp"

#include <Eigen/Eigenvalues>
#include <stdexcept>

namespace mcvio {

namespace {

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// d(ambient)/d(tangent) at x: the manifold's PlusJacobian, or identity.
Eigen::MatrixXd plusJacobian(const ceres::Manifold* m, const double* x, int ambient) {
  if (!m) return Eigen::MatrixXd::Identity(ambient, ambient);
  RowMajor J(m->AmbientSize(), m->TangentSize());
  m->PlusJacobian(x, J.data());
  return J;
}

}  // namespace

// r = r0 + J (x [-] x0), J fixed at marginalization time.
class PriorFactor final : public ceres::CostFunction {
 public:
  // Keeps its own copy of the linearisation, so the Marginalizer may go away.
  explicit PriorFactor(const Marginalizer& m) : m_(m) {
    for (double* b : m.kept_) mutable_parameter_block_sizes()->push_back(m.blocks_.at(b).ambient);
    set_num_residuals(static_cast<int>(m.r0_.size()));
  }

  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const int n = num_residuals();
    Eigen::VectorXd dx(n);
    int off = 0;
    std::vector<int> offsets;
    for (std::size_t k = 0; k < m_.kept_.size(); ++k) {
      const auto& blk = m_.blocks_.at(m_.kept_[k]);
      offsets.push_back(off);
      if (blk.manifold) {
        blk.manifold->Minus(params[k], m_.x0_[k].data(), dx.data() + off);
      } else {
        for (int i = 0; i < blk.ambient; ++i) dx[off + i] = params[k][i] - m_.x0_[k][static_cast<std::size_t>(i)];
      }
      off += blk.tangent;
    }
    Eigen::Map<Eigen::VectorXd>(residuals, n) = m_.r0_ + m_.J_ * dx;
    if (jacobians) {
      for (std::size_t k = 0; k < m_.kept_.size(); ++k) {
        if (!jacobians[k]) continue;
        const auto& blk = m_.blocks_.at(m_.kept_[k]);
        // d r / d ambient = J_k * d(x [-] x0)/d ambient, taken at x0 (first estimate).
        Eigen::MatrixXd minus_j = Eigen::MatrixXd::Identity(blk.tangent, blk.ambient);
        if (blk.manifold) {
          RowMajor mj(blk.tangent, blk.ambient);
          blk.manifold->MinusJacobian(m_.x0_[k].data(), mj.data());
          minus_j = mj;
        }
        Eigen::Map<RowMajor> out(jacobians[k], n, blk.ambient);
        out = m_.J_.middleCols(offsets[k], blk.tangent) * minus_j;
      }
    }
    return true;
  }

 private:
  const Marginalizer m_;
};

void Marginalizer::setManifold(double* block, int ambient, const ceres::Manifold* manifold) {
  auto [it, inserted] = blocks_.try_emplace(block);
  if (inserted) order_.push_back(block);
  Block& b = it->second;
  b.ambient = ambient;
  b.tangent = manifold ? manifold->TangentSize() : ambient;
  b.manifold = manifold;
}

void Marginalizer::addResidual(const ceres::CostFunction* cost, const ceres::LossFunction* loss, std::vector<double*> blocks) {
  const auto& sizes = cost->parameter_block_sizes();
  if (sizes.size() != blocks.size()) throw std::invalid_argument("Marginalizer: parameter block count mismatch");
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    auto it = blocks_.find(blocks[i]);
    if (it == blocks_.end()) setManifold(blocks[i], sizes[i], nullptr);
  }
  residuals_.push_back({cost, loss, std::move(blocks)});
}

void Marginalizer::marginalize(const std::set<double*>& drop) {
  // Tangent-space layout: dropped blocks first, then kept ones (blocks no factor touches,
  // e.g. given a manifold only, take no part).
  std::set<double*> used;
  for (const auto& r : residuals_) used.insert(r.blocks.begin(), r.blocks.end());
  std::vector<double*> order;
  for (double* ptr : order_)
    if (drop.count(ptr) && used.count(ptr)) order.push_back(ptr);
  const std::size_t n_drop = order.size();
  kept_.clear();
  for (double* ptr : order_)
    if (!drop.count(ptr) && used.count(ptr)) kept_.push_back(ptr), order.push_back(ptr);
  std::map<double*, int> offset;
  int dim = 0, m = 0;
  for (double* p : order) {
    offset[p] = dim;
    dim += blocks_[p].tangent;
    if (offset.size() == n_drop) m = dim;
  }
  if (n_drop == 0) m = 0;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(dim, dim);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(dim);
  for (const auto& res : residuals_) {
    const int nr = res.cost->num_residuals();
    Eigen::VectorXd r(nr);
    std::vector<RowMajor> jac;
    std::vector<double*> jptr;
    for (std::size_t i = 0; i < res.blocks.size(); ++i) {
      jac.emplace_back(nr, blocks_[res.blocks[i]].ambient);
      jptr.push_back(jac.back().data());
    }
    std::vector<const double*> params(res.blocks.begin(), res.blocks.end());
    if (!res.cost->Evaluate(params.data(), r.data(), jptr.data())) throw std::runtime_error("Marginalizer: factor evaluation failed");
    // Tangent-space Jacobians, robust-loss first-order weight.
    double w = 1.0;
    if (res.loss) {
      double rho[3];
      res.loss->Evaluate(r.squaredNorm(), rho);
      w = std::sqrt(std::max(rho[1], 0.0));
    }
    std::vector<Eigen::MatrixXd> jt;
    for (std::size_t i = 0; i < res.blocks.size(); ++i) {
      const Block& b = blocks_[res.blocks[i]];
      jt.push_back(w * Eigen::MatrixXd(jac[i]) * plusJacobian(b.manifold, res.blocks[i], b.ambient));
    }
    r *= w;
    for (std::size_t i = 0; i < res.blocks.size(); ++i) {
      const int oi = offset[res.blocks[i]], ti = blocks_[res.blocks[i]].tangent;
      g.segment(oi, ti) += jt[i].transpose() * r;
      for (std::size_t j = 0; j < res.blocks.size(); ++j) {
        const int oj = offset[res.blocks[j]], tj = blocks_[res.blocks[j]].tangent;
        H.block(oi, oj, ti, tj) += jt[i].transpose() * jt[j];
      }
    }
  }
  // Schur complement onto the kept blocks. Dropped scalar blocks that share no factor with
  // another dropped scalar (the inverse depths of a window's landmarks) form a diagonal
  // block: they go first, cheaply; the rest of the dropped block (a frame's pose and
  // speed-bias) is then inverted by eigen-decomposition (pseudo-inverse: gauge directions).
  std::vector<int> diag, rest_drop;
  {
    std::vector<int> scalar;
    for (std::size_t i = 0; i < n_drop; ++i)
      if (blocks_[order[i]].tangent == 1) scalar.push_back(offset[order[i]]);
    std::vector<char> coupled(static_cast<std::size_t>(dim), 0);
    for (int a : scalar)
      for (int b : scalar)
        if (a != b && H(a, b) != 0.0) coupled[static_cast<std::size_t>(a)] = 1;
    std::vector<char> is_diag(static_cast<std::size_t>(dim), 0);
    for (int a : scalar)
      if (!coupled[static_cast<std::size_t>(a)]) is_diag[static_cast<std::size_t>(a)] = 1;
    for (int i = 0; i < m; ++i) (is_diag[static_cast<std::size_t>(i)] ? diag : rest_drop).push_back(i);
  }
  std::vector<int> rest = rest_drop;  // the remaining dropped dimensions, then the kept ones
  for (int i = m; i < dim; ++i) rest.push_back(i);
  Eigen::MatrixXd Hr = H(rest, rest);
  Eigen::VectorXd gr = g(rest);
  if (!diag.empty()) {
    const Eigen::MatrixXd Hrd = H(rest, diag);
    Eigen::VectorXd dinv(static_cast<Eigen::Index>(diag.size()));
    for (std::size_t i = 0; i < diag.size(); ++i) {
      const double d = H(diag[i], diag[i]);
      dinv[static_cast<Eigen::Index>(i)] = d > 1e-8 ? 1.0 / d : 0.0;
    }
    Hr.noalias() -= Hrd * dinv.asDiagonal() * Hrd.transpose();
    gr.noalias() -= Hrd * (dinv.asDiagonal() * g(diag));
  }
  const int m2 = static_cast<int>(rest_drop.size());
  const int k = dim - m;
  const Eigen::MatrixXd Hmm = 0.5 * (Hr.topLeftCorner(m2, m2) + Hr.topLeftCorner(m2, m2).transpose());
  Eigen::MatrixXd Hmm_inv = Eigen::MatrixXd::Zero(m2, m2);
  if (m2 > 0) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Hmm);
    const Eigen::VectorXd ev = es.eigenvalues();
    Eigen::VectorXd inv(m2);
    for (int i = 0; i < m2; ++i) inv[i] = ev[i] > 1e-8 ? 1.0 / ev[i] : 0.0;
    Hmm_inv = es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
  }
  const Eigen::MatrixXd Hkm = Hr.bottomLeftCorner(k, m2);
  H_ = Hr.bottomRightCorner(k, k) - Hkm * Hmm_inv * Hkm.transpose();
  b_ = gr.tail(k) - Hkm * Hmm_inv * gr.head(m2);
  // As a residual: H = J^T J, b = J^T r0.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (H_ + H_.transpose()));
  const Eigen::VectorXd ev = es.eigenvalues();
  Eigen::VectorXd s(k), s_inv(k);
  for (int i = 0; i < k; ++i) {
    s[i] = ev[i] > 1e-8 ? std::sqrt(ev[i]) : 0.0;
    s_inv[i] = ev[i] > 1e-8 ? 1.0 / std::sqrt(ev[i]) : 0.0;
  }
  J_ = s.asDiagonal() * es.eigenvectors().transpose();
  r0_ = s_inv.asDiagonal() * es.eigenvectors().transpose() * b_;
  x0_.clear();
  for (double* p : kept_) x0_.emplace_back(p, p + blocks_[p].ambient);
}

ceres::CostFunction* Marginalizer::makePriorFactor() const {
  if (kept_.empty()) throw std::logic_error("Marginalizer: marginalize() first");
  return new PriorFactor(*this);
}

}  // namespace mcvio
