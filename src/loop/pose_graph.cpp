#include "mcvio/loop/pose_graph.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace mcvio {
namespace {

// Edge i -> j: the position of j in i's frame (i's odometry rotation, turned by i's heading
// correction) and the difference of the heading corrections, against what was measured.
struct EdgeResidual {
  Mat3 R_i_T;         // odometry rotation of i, transposed
  Vec3 t_ij;          // measured: R_i^T (p_j - p_i)
  double dpsi;        // measured: psi_j - psi_i (heading corrections)
  Eigen::Matrix4d W;  // square root of the information of [t_ij, dpsi]: the residual is W r

  template <typename T>
  bool operator()(const T* psi_i, const T* p_i, const T* psi_j, const T* p_j, T* r) const {
    using std::atan2, std::cos, std::sin;
    const T dx = p_j[0] - p_i[0], dy = p_j[1] - p_i[1], dz = p_j[2] - p_i[2];
    const T c = cos(psi_i[0]), s = sin(psi_i[0]);
    const T x = c * dx + s * dy, y = -s * dx + c * dy;  // Rz(-psi_i) d
    T e[4];
    for (int k = 0; k < 3; ++k) e[k] = T(R_i_T(k, 0)) * x + T(R_i_T(k, 1)) * y + T(R_i_T(k, 2)) * dz - T(t_ij[k]);
    const T a = psi_j[0] - psi_i[0] - T(dpsi);
    e[3] = atan2(sin(a), cos(a));
    for (int k = 0; k < 4; ++k) r[k] = T(W(k, 0)) * e[0] + T(W(k, 1)) * e[1] + T(W(k, 2)) * e[2] + T(W(k, 3)) * e[3];
    return true;
  }
};

}  // namespace

struct PoseGraph::Impl {
  PoseGraphOptions o;
  struct Node {
    Timestamp t;
    Pose odom;
    double psi = 0;  // heading correction
    Vec3 p;          // corrected position
  };
  std::vector<Node> nodes;
  struct Loop {
    int from, to;
    Vec3 t_ij;
    double dpsi;
    Eigen::Matrix4d W;
  };
  std::vector<Loop> loops;
  std::size_t dropped = 0;

  EdgeResidual edge(int i, const Vec3& t_ij, double dpsi, double sigma_t, double sigma_psi) const {
    const Eigen::Vector4d w(1 / sigma_t, 1 / sigma_t, 1 / sigma_t, 1 / sigma_psi);
    return edge(i, t_ij, dpsi, Eigen::Matrix4d(w.asDiagonal()));
  }
  EdgeResidual edge(int i, const Vec3& t_ij, double dpsi, const Eigen::Matrix4d& W) const {
    return {nodes[static_cast<std::size_t>(i)].odom.R().transpose(), t_ij, dpsi, W};
  }
  void solve();
};

PoseGraph::PoseGraph(PoseGraphOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->o = options;
}
PoseGraph::~PoseGraph() = default;

int PoseGraph::addNode(Timestamp t, const Pose& T) {
  auto& n = impl_->nodes;
  if (!n.empty() && t <= n.back().t) throw std::invalid_argument("PoseGraph::addNode: times must increase");
  // A new node starts with the correction of the one before it, so that it continues where
  // the corrected graph is.
  Impl::Node node{t, T, 0, T.p()};
  if (!n.empty()) {
    const Pose C = correction(size() - 1);
    node.psi = n.back().psi;
    node.p = C * T.p();
  }
  n.push_back(node);
  return size() - 1;
}

void PoseGraph::addLoop(int from, int to, const Pose& T_world_to, const Eigen::Matrix4d& information) {
  const auto& n = impl_->nodes;
  const auto& o = impl_->o;
  if (from < 0 || to < 0 || from >= size() || to >= size() || from == to)
    throw std::out_of_range("PoseGraph::addLoop: node index");
  const Pose& A = n[static_cast<std::size_t>(from)].odom;
  const Pose& B = n[static_cast<std::size_t>(to)].odom;
  const double dpsi = headingOf(T_world_to.R() * B.R().transpose());
  // The measurement's covariance in the residual's coordinates [R_A^T p, psi] (a rotation of
  // the position block, the order changed), widened by the loop sigmas.
  Eigen::Matrix4d cov = Eigen::Matrix4d::Zero();
  if (information.allFinite() && information.norm() > 0) {
    Eigen::Matrix4d M = Eigen::Matrix4d::Zero();  // [p; psi] = M [psi; p]
    M.block<3, 3>(0, 1) = A.R().transpose();
    M(3, 0) = 1;
    const Eigen::Matrix4d c = information.ldlt().solve(Eigen::Matrix4d::Identity());
    if (c.allFinite()) cov = M * c * M.transpose();
  }
  const Eigen::Vector4d floor(o.loop_sigma_m * o.loop_sigma_m, o.loop_sigma_m * o.loop_sigma_m,
                              o.loop_sigma_m * o.loop_sigma_m, o.loop_sigma_yaw_rad * o.loop_sigma_yaw_rad);
  cov += Eigen::Matrix4d(floor.asDiagonal());
  cov = 0.5 * (cov + cov.transpose());
  const Eigen::Matrix4d info = cov.ldlt().solve(Eigen::Matrix4d::Identity());
  // W with W^T W = info: the transposed Cholesky factor.
  const Eigen::Matrix4d W = Eigen::LLT<Eigen::Matrix4d>(0.5 * (info + info.transpose())).matrixU();
  impl_->loops.push_back({from, to, A.R().transpose() * (T_world_to.p() - A.p()), dpsi, W});
}

void PoseGraph::Impl::solve() {
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  auto add = [&](int i, int j, const EdgeResidual& e, ceres::LossFunction* loss) {
    auto& a = nodes[static_cast<std::size_t>(i)];
    auto& b = nodes[static_cast<std::size_t>(j)];
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<EdgeResidual, 4, 1, 3, 1, 3>(new EdgeResidual(e)), loss,
                             &a.psi, a.p.data(), &b.psi, b.p.data());
  };
  for (int j = 1; j < static_cast<int>(nodes.size()); ++j) {
    const Pose& B = nodes[static_cast<std::size_t>(j)].odom;
    for (int i = std::max(0, j - o.neighbours); i < j; ++i) {
      const Pose& A = nodes[static_cast<std::size_t>(i)].odom;
      // Each step of the odometry is counted by `neighbours` edges: their sigmas widened by
      // the square root of that, so that the chain's information is the odometry's once.
      const double d = (B.p() - A.p()).norm(), widen = std::sqrt(static_cast<double>(std::max(1, o.neighbours)));
      add(i, j,
          edge(i, A.R().transpose() * (B.p() - A.p()), 0.0,
               widen * std::max(o.odometry_sigma_m, o.odometry_sigma_per_m * d),
               widen * std::max(o.odometry_sigma_yaw_rad, o.odometry_sigma_yaw_per_m * d)),
          nullptr);
    }
  }
  // Huber: convex, so a loop that starts many sigmas off (the drift it corrects) still pulls
  // the graph to the minimum; wrong loops are dropped after the solve instead.
  for (const auto& l : loops) add(l.from, l.to, edge(l.from, l.t_ij, l.dpsi, l.W), new ceres::HuberLoss(1.0));
  problem.SetParameterBlockConstant(&nodes[0].psi);
  problem.SetParameterBlockConstant(nodes[0].p.data());
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  if (!ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE))
    so.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  so.max_num_iterations = o.max_iterations;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
}

double PoseGraph::optimize() {
  auto& d = *impl_;
  if (d.nodes.size() < 2 || d.loops.empty()) return 0;
  const auto t0 = std::chrono::steady_clock::now();
  d.solve();
  // Loops the solution cannot explain were wrong: drop them and solve again.
  const std::size_t before = d.loops.size();
  std::erase_if(d.loops, [&](const Impl::Loop& l) {
    const EdgeResidual e = d.edge(l.from, l.t_ij, l.dpsi, l.W);
    const auto& a = d.nodes[static_cast<std::size_t>(l.from)];
    const auto& b = d.nodes[static_cast<std::size_t>(l.to)];
    double r[4];
    e(&a.psi, a.p.data(), &b.psi, b.p.data(), r);
    return Eigen::Map<const Eigen::Vector4d>(r).norm() > d.o.loop_outlier_sigmas;
  });
  if (d.loops.size() < before) {
    d.dropped += before - d.loops.size();
    // Back to the odometry, then solve with the loops left.
    for (auto& n : d.nodes) {
      n.psi = 0;
      n.p = n.odom.p();
    }
    if (!d.loops.empty()) d.solve();
  }
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

std::size_t PoseGraph::droppedLoops() const {
  return impl_->dropped;
}

int PoseGraph::size() const {
  return static_cast<int>(impl_->nodes.size());
}
std::size_t PoseGraph::loops() const {
  return impl_->loops.size();
}
Timestamp PoseGraph::time(int i) const {
  return impl_->nodes.at(static_cast<std::size_t>(i)).t;
}
const Pose& PoseGraph::odometry(int i) const {
  return impl_->nodes.at(static_cast<std::size_t>(i)).odom;
}

Pose PoseGraph::pose(int i) const {
  const auto& n = impl_->nodes.at(static_cast<std::size_t>(i));
  return Pose(rotationAboutZ(n.psi) * n.odom.R(), n.p);
}

Pose PoseGraph::correction(int i) const {
  return pose(i) * odometry(i).inverse();
}

int PoseGraph::nodeAtOrBefore(Timestamp t) const {
  const auto& n = impl_->nodes;
  const auto it = std::upper_bound(n.begin(), n.end(), t, [](Timestamp x, const Impl::Node& a) { return x < a.t; });
  return static_cast<int>(it - n.begin()) - 1;
}

}  // namespace mcvio
