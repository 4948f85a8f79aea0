#include "mcvio/sim/scene.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "mcvio/core/error.hpp"

namespace mcvio::sim {

int Scene::addTexture(Texture t) {
  textures_.push_back(std::move(t));
  return static_cast<int>(textures_.size()) - 1;
}

int Scene::addMaterial(const Material& m) {
  if (m.texture >= static_cast<int>(textures_.size())) throw Error("scene", "material refers to a missing texture");
  materials_.push_back(m);
  return static_cast<int>(materials_.size()) - 1;
}

void Scene::addQuad(const Vec3& origin, const Vec3& u, const Vec3& v, int material, const Vec2& tex_offset) {
  Quad q;
  q.origin = origin;
  q.u_len = u.norm();
  q.v_len = v.norm();
  if (q.u_len <= 0 || q.v_len <= 0) throw Error("scene", "degenerate rectangle");
  q.u_dir = u / q.u_len;
  q.v_dir = v / q.v_len;
  q.normal = q.u_dir.cross(q.v_dir).normalized();
  q.material = material;
  q.tex_offset = tex_offset;
  // One soft directional light so that faces of a box differ in brightness.
  static const Vec3 light = Vec3(0.3, 0.5, 0.8).normalized();
  q.lambert = static_cast<float>(0.6 + 0.4 * std::abs(q.normal.dot(light)));
  quads_.push_back(q);
}

void Scene::addBox(const Vec3& c, const Vec3& s, double yaw, int material, const Vec2& tex_offset) {
  const Vec3 ex(std::cos(yaw), std::sin(yaw), 0), ey(-std::sin(yaw), std::cos(yaw), 0), ez(0, 0, 1);
  const Vec3 X = ex * s.x(), Y = ey * s.y(), Z = ez * s.z();
  const Vec3 o = c - 0.5 * X - 0.5 * Y;  // bottom corner
  // Surfaces are two-sided, so face orientation only matters for the lighting term.
  addQuad(o, Y, Z, material, tex_offset);
  addQuad(o + X, Y, Z, material, tex_offset + Vec2(1, 0));
  addQuad(o, X, Z, material, tex_offset + Vec2(2, 0));
  addQuad(o + Y, X, Z, material, tex_offset + Vec2(3, 0));
  addQuad(o + Z, X, Y, material, tex_offset + Vec2(4, 0));  // top; the bottom stands on the floor
}

bool Scene::hitQuad(int qi, const Vec3& o, const Vec3& d, double& t, double& u, double& v) const {
  const Quad& q = quads_[qi];
  const double denom = d.dot(q.normal);
  if (std::abs(denom) < 1e-12) return false;
  const double tt = (q.origin - o).dot(q.normal) / denom;
  if (tt <= 1e-6 || tt >= t) return false;
  const Vec3 p = o + tt * d - q.origin;
  const double uu = p.dot(q.u_dir), vv = p.dot(q.v_dir);
  if (uu < 0 || vv < 0 || uu > q.u_len || vv > q.v_len) return false;
  t = tt;
  u = uu;
  v = vv;
  return true;
}

int Scene::buildNode(int first, int count) {
  Node node;
  for (int i = first; i < first + count; ++i) {
    const Quad& q = quads_[order_[i]];
    node.box.extend(q.origin);
    node.box.extend(q.origin + q.u_dir * q.u_len);
    node.box.extend(q.origin + q.v_dir * q.v_len);
    node.box.extend(q.origin + q.u_dir * q.u_len + q.v_dir * q.v_len);
  }
  const int index = static_cast<int>(nodes_.size());
  nodes_.push_back(node);
  if (count <= 2) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    return index;
  }
  int axis;
  node.box.sizes().maxCoeff(&axis);
  auto centre = [&](int qi) {
    const Quad& q = quads_[qi];
    return (q.origin + 0.5 * q.u_dir * q.u_len + 0.5 * q.v_dir * q.v_len)[axis];
  };
  const int mid = first + count / 2;
  std::nth_element(order_.begin() + first, order_.begin() + mid, order_.begin() + first + count,
                   [&](int a, int b) { return centre(a) < centre(b); });
  const int l = buildNode(first, mid - first);
  const int r = buildNode(mid, first + count - mid);
  nodes_[index].left = l;
  nodes_[index].right = r;
  nodes_[index].axis = axis;
  return index;
}

void Scene::build() {
  if (quads_.empty()) throw Error("scene", "no surfaces");
  order_.resize(quads_.size());
  std::iota(order_.begin(), order_.end(), 0);
  nodes_.clear();
  buildNode(0, static_cast<int>(quads_.size()));
}

namespace {
// Slab test; returns the entry distance or +inf.
double rayBox(const Eigen::AlignedBox3d& b, const Vec3& o, const Vec3& inv_d) {
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    double a = (b.min()[k] - 1e-9 - o[k]) * inv_d[k], c = (b.max()[k] + 1e-9 - o[k]) * inv_d[k];
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
    if (t0 > t1) return std::numeric_limits<double>::infinity();
  }
  return t0;
}
}  // namespace

std::optional<Hit> Scene::intersect(const Vec3& o, const Vec3& d, int hint) const {
  const Vec3 inv_d(1.0 / d.x(), 1.0 / d.y(), 1.0 / d.z());
  double t = std::numeric_limits<double>::infinity(), u = 0, v = 0;
  int best = -1;
  if (hint >= 0 && hitQuad(hint, o, d, t, u, v)) best = hint;
  int stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    if (rayBox(n.box, o, inv_d) >= t) continue;
    if (n.left < 0) {
      for (int i = n.first; i < n.first + n.count; ++i)
        if (order_[i] != best && hitQuad(order_[i], o, d, t, u, v)) best = order_[i];
    } else if (d[n.axis] > 0) {  // visit the nearer child first (pushed last)
      stack[top++] = n.right;
      stack[top++] = n.left;
    } else {
      stack[top++] = n.left;
      stack[top++] = n.right;
    }
  }
  if (best < 0) return std::nullopt;
  return Hit{t, best, u, v};
}

std::optional<Hit> Scene::intersectQuad(int quad, const Vec3& o, const Vec3& d) const {
  double t = std::numeric_limits<double>::infinity(), u = 0, v = 0;
  if (!hitQuad(quad, o, d, t, u, v)) return std::nullopt;
  return Hit{t, quad, u, v};
}

Vec3 Scene::point(const Hit& h) const {
  const Quad& q = quads_[h.quad];
  return q.origin + h.u * q.u_dir + h.v * q.v_dir;
}

float Scene::shade(const Hit& h, double footprint_m) const {
  const Quad& q = quads_[h.quad];
  const Material& m = materials_[q.material];
  if (m.texture < 0) return m.uniform * q.lambert;
  return m.albedo * q.lambert *
         textures_[m.texture].sample(h.u + q.tex_offset.x(), h.v + q.tex_offset.y(), footprint_m);
}

PointCloud Scene::samplePoints(double density, std::uint64_t seed) const {
  // The map's size is known before it is drawn: a large scene at a high density is refused
  // rather than left to exhaust memory (2e7 points are 1.2 GB as doubles, 0.4 GB in map.ply).
  double expected = 0;
  for (std::size_t qi = 0; qi < quads_.size(); ++qi)
    if (textured(static_cast<int>(qi))) expected += quads_[qi].u_len * quads_[qi].v_len * density;
  if (!(expected <= 2e7))
    throw Error("output.map_density", "the map would hold " + std::to_string(static_cast<long long>(std::min(expected, 9e18))) +
                                          " points (at most 2e7): lower the density or the scene's size");
  PointCloud cloud;
  const auto at_most = static_cast<std::size_t>(expected) + quads_.size();  // each quad's count rounded
  cloud.points.reserve(at_most);
  cloud.normals.reserve(at_most);
  cloud.colors.reserve(at_most);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u01(0, 1);
  for (std::size_t qi = 0; qi < quads_.size(); ++qi) {
    if (!textured(static_cast<int>(qi))) continue;
    const Quad& q = quads_[qi];
    const auto n = static_cast<std::size_t>(std::llround(q.u_len * q.v_len * density));
    for (std::size_t k = 0; k < n; ++k) {
      Hit h{0, static_cast<int>(qi), u01(rng) * q.u_len, u01(rng) * q.v_len};
      cloud.points.push_back(point(h));
      cloud.normals.push_back(q.normal);
      const auto g = static_cast<std::uint8_t>(std::clamp(255.f * shade(h, 0.0), 0.f, 255.f));
      cloud.colors.push_back({g, g, g});
    }
  }
  return cloud;
}

// ---- built-in scenes -----------------------------------------------------------------------

namespace {

struct Builder {
  Scene scene;
  std::mt19937_64 rng;
  const SceneSpec& spec;
  std::vector<int> textured;  // materials with textures
  int uniform_wall, uniform_floor;

  explicit Builder(const SceneSpec& s) : rng(s.seed), spec(s) {
    const TextureStyle styles[] = {TextureStyle::Mixed, TextureStyle::Posters, TextureStyle::Blobs, TextureStyle::Noise,
                                   TextureStyle::Mixed, TextureStyle::Posters};
    for (int i = 0; i < 6; ++i) {
      const int t = scene.addTexture(Texture::procedural(styles[i], s.seed * 31 + static_cast<std::uint64_t>(i), s.texture_size,
                                                         s.texel_m * (i == 3 ? 2.0 : 1.0)));
      textured.push_back(scene.addMaterial({t, 0.8f + 0.05f * static_cast<float>(i % 4), 0.6f}));
    }
    for (const auto& img : s.texture_images) {
      const int t = scene.addTexture(Texture::fromImage(img, s.texture_size, s.texel_m));
      textured.push_back(scene.addMaterial({t, 0.9f, 0.6f}));
    }
    uniform_wall = scene.addMaterial({-1, 1.0f, 0.72f});
    uniform_floor = scene.addMaterial({-1, 1.0f, 0.45f});
  }
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
  int anyTexture() { return textured[static_cast<std::size_t>(uniform(0, static_cast<double>(textured.size()) - 1e-9))]; }
  Vec2 offset() { return Vec2(uniform(0, 50), uniform(0, 50)); }
  int wallMaterial() { return uniform(0, 1) < spec.textureless_fraction ? uniform_wall : anyTexture(); }

  // A wall from a to b (floor points) of height h, split into segments of ~2-5 m so that
  // textures vary and some segments may be uniform. Normal faces the left of a->b.
  void wall(const Vec3& a, const Vec3& b, double h, bool allow_uniform = true) {
    const double len = (b - a).head<2>().norm();
    double s = 0;
    while (s < len - 1e-9) {
      const double seg = std::min(len - s, uniform(2.0, 5.0));
      const Vec3 dir = (b - a) / len;
      scene.addQuad(a + s * dir, seg * dir, Vec3(0, 0, h), allow_uniform ? wallMaterial() : anyTexture(), offset());
      s += seg;
    }
  }
  // Boxes placed in [x0,x1]x[y0,y1], kept `clearance` away from the trajectory's samples.
  void boxes(int n, double x0, double x1, double y0, double y1, double min_size, double max_size, double max_h,
             const std::vector<Vec3>& keep_clear, double clearance) {
    for (int k = 0, tries = 0; k < n && tries < 400; ++tries) {
      const Vec3 size(uniform(min_size, max_size), uniform(min_size, max_size), uniform(0.4, max_h));
      const Vec3 c(uniform(x0 + size.x(), x1 - size.x()), uniform(y0 + size.y(), y1 - size.y()), 0);
      const double r = 0.5 * size.head<2>().norm() + clearance;
      bool ok = true;
      for (const auto& p : keep_clear)
        if ((p.head<2>() - c.head<2>()).norm() < r && p.z() < size.z() + clearance) { ok = false; break; }
      if (!ok) continue;
      scene.addBox(c, size, uniform(-0.3, 0.3), anyTexture(), offset());
      ++k;
    }
  }
};

}  // namespace

Scene buildScene(const SceneSpec& spec, const PoseSpline* trajectory) {
  Builder b(spec);
  // Trajectory samples (every 0.2 s) for fitting and for keeping furniture out of the way.
  std::vector<Vec3> path;
  Eigen::AlignedBox3d box;
  if (trajectory) {
    for (Timestamp t = trajectory->startTime(); t <= trajectory->endTime(); t += fromMillis(200)) {
      path.push_back(trajectory->pose(t).p());
      box.extend(path.back());
    }
  }
  Vec3 size = spec.size, c = spec.center;
  if (spec.fit_to_trajectory && !box.isEmpty()) {
    const double m = spec.margin;
    size.x() = std::max(size.x(), box.sizes().x() + 2 * m);
    size.y() = std::max(size.y(), box.sizes().y() + 2 * m);
    size.z() = std::max(size.z(), box.max().z() + m);
    c.head<2>() = box.center().head<2>();
    c.z() = std::min(c.z(), box.min().z() - 0.3);
  }
  const double x0 = c.x() - size.x() / 2, x1 = c.x() + size.x() / 2, y0 = c.y() - size.y() / 2, y1 = c.y() + size.y() / 2;
  const double z0 = c.z(), h = size.z();
  b.scene.setFloorZ(z0);
  auto at = [&](double x, double y) { return Vec3(x, y, z0); };
  const auto floor_ceiling = [&](double ax, double bx, double ay, double by, int fm, int cm) {
    b.scene.addQuad(Vec3(ax, ay, z0), Vec3(bx - ax, 0, 0), Vec3(0, by - ay, 0), fm, b.offset());
    b.scene.addQuad(Vec3(ax, ay, z0 + h), Vec3(0, by - ay, 0), Vec3(bx - ax, 0, 0), cm, b.offset());
  };

  if (spec.type == "room" || spec.type == "hall") {
    const bool hall = spec.type == "hall";
    floor_ceiling(x0, x1, y0, y1, b.anyTexture(), hall ? b.anyTexture() : b.textured[3]);
    b.wall(at(x0, y0), at(x1, y0), h);
    b.wall(at(x1, y0), at(x1, y1), h);
    b.wall(at(x1, y1), at(x0, y1), h);
    b.wall(at(x0, y1), at(x0, y0), h);
    b.boxes(spec.boxes, x0 + 0.2, x1 - 0.2, y0 + 0.2, y1 - 0.2, hall ? 1.0 : 0.4, hall ? 4.0 : 1.4, hall ? 5.0 : 1.8, path,
            hall ? 1.5 : 0.8);
  } else if (spec.type == "corridor") {
    // Along +x from the start; the left wall (+y) is uniform for long stretches.
    const double L = size.x(), w = size.y(), cx0 = c.x(), cy = c.y();
    const double ya = cy - w / 2, yb = cy + w / 2;
    floor_ceiling(cx0, cx0 + L, ya, yb, b.textured[3], b.uniform_wall);
    b.wall(at(cx0, ya), at(cx0 + L, ya), h, false);           // right wall, textured, faces +y
    double s = 0;
    bool textured = true;
    while (s < L) {  // left wall: short textured patches between long uniform stretches
      const double seg = std::min(L - s, textured ? b.uniform(1.5, 3.0) : b.uniform(6.0, 12.0));
      b.scene.addQuad(at(cx0 + s + seg, yb), Vec3(-seg, 0, 0), Vec3(0, 0, h), textured ? b.anyTexture() : b.uniform_wall, b.offset());
      s += seg;
      textured = !textured && b.uniform(0, 1) > spec.textureless_fraction;
    }
    b.wall(at(cx0 + L, ya), at(cx0 + L, yb), h, false);
    b.wall(at(cx0, yb), at(cx0, ya), h, false);
  } else if (spec.type == "room-corridor") {
    // A room with a corridor leaving its +x wall: x in [x1, x1 + L], |y - cy| < w/2.
    const double L = 20.0, w = 2.5, cy = c.y();
    const double xr = c.x() + 4.0;  // room spans [xr - 8, xr], the corridor continues beyond
    const double rx0 = xr - 8.0, ry0 = cy - 4.0, ry1 = cy + 4.0;
    floor_ceiling(rx0, xr, ry0, ry1, b.anyTexture(), b.textured[3]);
    floor_ceiling(xr, xr + L, cy - w / 2, cy + w / 2, b.textured[3], b.uniform_wall);
    b.wall(at(rx0, ry0), at(xr, ry0), h);
    b.wall(at(xr, ry0), at(xr, cy - w / 2), h);
    b.wall(at(xr, cy + w / 2), at(xr, ry1), h);
    b.wall(at(xr, ry1), at(rx0, ry1), h);
    b.wall(at(rx0, ry1), at(rx0, ry0), h);
    b.wall(at(xr, cy - w / 2), at(xr + L, cy - w / 2), h);
    b.wall(at(xr + L, cy - w / 2), at(xr + L, cy + w / 2), h, false);
    b.wall(at(xr + L, cy + w / 2), at(xr, cy + w / 2), h);
    b.boxes(spec.boxes, rx0 + 0.2, xr - 0.2, ry0 + 0.2, ry1 - 0.2, 0.4, 1.2, 1.6, path, 0.8);
  } else if (spec.type == "yard") {
    // Open ground with building facades around; the sky is empty (no surface).
    const double R = std::max(size.x(), size.y());
    b.scene.addQuad(Vec3(c.x() - 2 * R, c.y() - 2 * R, z0), Vec3(4 * R, 0, 0), Vec3(0, 4 * R, 0), b.textured[3], b.offset());
    const int n = std::max(6, spec.boxes);
    for (int k = 0; k < n; ++k) {
      const double ang = 2 * M_PI * k / n + b.uniform(-0.2, 0.2);
      const double dist = 0.5 * R + b.uniform(2.0, 8.0);
      const Vec3 bs(b.uniform(6, 14), b.uniform(6, 14), b.uniform(6, 16));
      b.scene.addBox(Vec3(c.x() + dist * std::cos(ang) * 1.2, c.y() + dist * std::sin(ang) * 1.2, z0), bs, ang,
                     b.anyTexture(), b.offset());
    }
  } else {
    throw Error("scene.type", "unknown scene '" + spec.type + "' (room, corridor, room-corridor, hall, yard)");
  }
  b.scene.build();
  return std::move(b.scene);
}

}  // namespace mcvio::sim
