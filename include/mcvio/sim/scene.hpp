#pragma once
// A textured world of planar rectangles (walls, floors, box faces) with a BVH for ray casts.
// Built-in scenes: room, corridor, room-corridor, hall, yard; each can be fitted around a
// trajectory so that a replayed path never leaves it or passes through furniture.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "mcvio/core/geometry.hpp"
#include "mcvio/io/point_cloud_io.hpp"
#include "mcvio/sim/spline.hpp"
#include "mcvio/sim/texture.hpp"

namespace mcvio::sim {

struct Material {
  int texture = -1;        ///< index into the scene's textures; -1: uniform (textureless)
  float albedo = 1.0f;     ///< multiplies the texture
  float uniform = 0.6f;    ///< brightness of a uniform material
};

struct Quad {
  Vec3 origin;          ///< one corner
  Vec3 u_dir, v_dir;    ///< unit edge directions
  double u_len, v_len;  ///< edge lengths [m]
  Vec3 normal;          ///< u_dir x v_dir
  int material;
  Vec2 tex_offset;      ///< texture coordinates of the origin [m], so repeated textures differ
  float lambert;        ///< brightness factor of the light on this face
};

struct Hit {
  double t;             ///< distance along the (unit) ray [m]
  int quad;
  double u, v;          ///< position on the quad [m]
};

struct SceneSpec {
  std::string type = "room";      ///< room | corridor | room-corridor | hall | yard
  Vec3 size = Vec3(8, 8, 3.5);    ///< extent [m] (corridor: length, width, height)
  Vec3 center = Vec3(0, 0, 0);    ///< floor centre (corridor: its start)
  bool fit_to_trajectory = true;  ///< grow/move the scene around the trajectory
  double margin = 1.5;            ///< free space kept around the trajectory [m]
  int boxes = 8;                  ///< furniture / machines / buildings
  double textureless_fraction = 0.0;  ///< share of wall segments that are uniform (corridor: its left wall)
  int texture_size = 1024;
  double texel_m = 0.004;
  std::vector<ImageU8> texture_images;  ///< pictures used as textures besides the procedural ones
  std::uint64_t seed = 1;
};

class Scene {
 public:
  int addTexture(Texture t);
  int addMaterial(const Material& m);
  /// Rectangle spanned by edge vectors u and v from `origin`.
  void addQuad(const Vec3& origin, const Vec3& u, const Vec3& v, int material, const Vec2& tex_offset = Vec2::Zero());
  /// Axis-aligned box (rotated by yaw about z) with outward faces; `floor_z` is its bottom.
  void addBox(const Vec3& bottom_center, const Vec3& size, double yaw, int material, const Vec2& tex_offset);
  /// Must be called after the last addQuad and before intersect().
  void build();

  /// Nearest surface along a unit ray. `hint` (a quad index, or -1) is tried first: rays of
  /// neighbouring pixels mostly hit the same quad, and its distance then prunes the BVH.
  std::optional<Hit> intersect(const Vec3& origin, const Vec3& dir, int hint = -1) const;
  /// The hit of a ray with one given quad, if any.
  std::optional<Hit> intersectQuad(int quad, const Vec3& origin, const Vec3& dir) const;
  /// Surface brightness in [0, 1] at a hit, texture filtered to the footprint [m].
  float shade(const Hit& hit, double footprint_m) const;
  bool textured(int quad) const { return materials_[quads_[quad].material].texture >= 0; }
  Vec3 point(const Hit& hit) const;

  const std::vector<Quad>& quads() const { return quads_; }
  /// Height of the floor every built-in scene stands on (z of its ground quad).
  double floorZ() const { return floor_z_; }
  void setFloorZ(double z) { floor_z_ = z; }
  const std::vector<Material>& materials() const { return materials_; }
  /// Random points on the textured surfaces, `density` per square metre, grey colour.
  PointCloud samplePoints(double density, std::uint64_t seed) const;

 private:
  struct Node {
    Eigen::AlignedBox3d box;
    int left = -1, right = -1, first = 0, count = 0, axis = 0;
  };
  int buildNode(int first, int count);
  bool hitQuad(int q, const Vec3& o, const Vec3& d, double& t, double& u, double& v) const;

  std::vector<Texture> textures_;
  std::vector<Material> materials_;
  std::vector<Quad> quads_;
  double floor_z_ = 0;
  std::vector<int> order_;  // quad indices in BVH leaf order
  std::vector<Node> nodes_;
};

/// A built-in scene; `trajectory` (may be null) is what the scene is fitted around.
Scene buildScene(const SceneSpec& spec, const PoseSpline* trajectory);

}  // namespace mcvio::sim
