// Scene geometry for the simulated sensor head: planes (finite rectangles or
// infinite), boxes and cylinders in the robot base frame, mm; planes and
// cylinder sides may carry a gap (a butt seam), and the scene lists its true
// weld seams for the ground-truth evaluation (tools/sim_eval).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <optional>
#include <string>

#include "algo/core/status.h"
#include "config/limits.h"

namespace seamhead::sim {

struct Material {
  double albedo = 0.45;    // diffuse reflectance 0..1
  double specular = 0.2;   // Blinn–Phong specular weight
  double shininess = 200;  // Blinn–Phong exponent (steel: 100–1000)
  // Optional printed chessboard on a plane: checker_cols x checker_rows
  // squares of checker_mm, centred on the plane's origin, the square at the
  // local (-x, -y) corner dark; outside the board the albedo above holds.
  double checker_mm = 0;
  int checker_cols = 0, checker_rows = 0;
  double dark_albedo = 0.04;

  // Diffuse albedo at a point of the primitive's local frame.
  double AlbedoAt(const Eigen::Vector3d& local) const;
};

// A narrow gap in a surface: the butt seam between two plates (or two pipes)
// flush with each other. The surface is not hit inside the gap; rays go on to
// whatever lies behind (a backing plate, the inside of the pipe).
//  plane: the gap's centre curve runs along local y over the plane's y extent,
//    x(y) = offset_mm + amplitude_mm * sin(2 pi y / period_mm + phase_rad)
//    (amplitude 0: a straight line). A point is in the gap when its distance
//    to the curve, perpendicular to the curve, is below half the width; the
//    width varies linearly with y, width_start_mm at y = -size.y/2 to
//    width_end_mm at y = +size.y/2. The plane must be bounded.
//  cylinder: a ring around the side, |z - z_mm| < width_start_mm / 2 (local z
//    along the axis); caps are not affected.
struct Gap {
  bool enabled = false;
  double offset_mm = 0, amplitude_mm = 0, period_mm = 0, phase_rad = 0;
  double width_start_mm = 0, width_end_mm = 0;
  double z_mm = 0;  // cylinder: centre of the ring along the axis
};

struct Primitive {
  enum class Type { kPlane, kBox, kCylinder };
  Type type = Type::kPlane;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  // local -> robot frame
  // plane: size x,y (0 = unbounded), normal = local +z.
  // box: full edge lengths x,y,z centred on the origin.
  // cylinder: radius = size.x, length = size.z along local z, centred.
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  Material material;
  Gap gap;  // planes and cylinders only

  // Plane gap: the centre curve's x at local y, its slope dx/dy and dx²/dy².
  double GapCentreX(double y) const;
  double GapSlope(double y) const;
  // The gap's width at local y (plane; a cylinder's ring has one width).
  double GapWidthAt(double y) const;
  // Plane gap: local y of the centre curve's point nearest to (x, y) (a few
  // Newton steps from y; the point must be within a few mm of the curve) and
  // the distance to it.
  double GapNearestY(double x, double y, double* distance) const;
  // Signed distance (mm, in the surface) of a local surface point from the
  // gap's nearer edge: negative inside the gap. +inf without a gap; points
  // more than at_least_mm from the gap may return any value of at least that
  // (a quick rejection spares them the nearest-point search).
  double GapEdgeDistance(const Eigen::Vector3d& local, double at_least_mm = 2.0) const;
  bool InGap(const Eigen::Vector3d& local) const { return gap.enabled && GapEdgeDistance(local) < 0; }
};

struct Hit {
  double t = 0;            // ray parameter (ray direction is unit: mm)
  Eigen::Vector3d normal;  // unit, robot frame, facing the ray origin
  int object = -1;
  Eigen::Vector3d local = Eigen::Vector3d::Zero();  // hit point in the primitive's frame
};

// A true weld seam of the scene, for the ground-truth evaluation of measured
// seams. Its curve comes from the geometry:
//  kGapOf: the centre curve of the gap of `object` (a plane or a cylinder), on
//    the surface, with the gap's width at each point;
//  kLine: the segment from_mm -> to_mm (a fillet or lap corner);
//  kIntersection: the intersection curve of the cylinders `object` and `other`.
struct SeamTruth {
  enum class Type { kButt, kFillet, kLap, kSaddle };
  enum class Source { kGapOf, kLine, kIntersection };
  Type type = Type::kButt;
  Source source = Source::kLine;
  int object = -1, other = -1;
  Eigen::Vector3d from_mm = Eigen::Vector3d::Zero(), to_mm = Eigen::Vector3d::Zero();
};
const char* SeamTruthTypeName(SeamTruth::Type type);  // "butt", "fillet", "lap", "saddle"

// Light that does not change over the frames of a scan: the ambient level
// (overriding the rig's) and an optional point glow (a welding arc nearby):
// irradiance glow_power * (reference_mm / d)^2 at distance d, in units of full
// projector white (radiometry.reference_mm); shaded like the projector's
// light (diffuse cosine and Blinn-Phong highlight), shadowed by the scene.
struct Environment {
  std::optional<double> ambient;  // fraction of full projector white; empty: the rig's
  bool glow = false;
  Eigen::Vector3d glow_position_mm = Eigen::Vector3d::Zero();  // robot frame
  double glow_power = 0;
};

// One-bounce interreflection of the projector's light between surfaces,
// sample counts per camera pixel (0 = that part off). The diffuse directions
// are the same for every pixel (in the frame of its normal), drawn once from
// the seed, so the diffuse indirect light varies smoothly over a surface; the
// glossy ones are a stratified set jittered per pixel (from the seed and the
// pixel), so a blurred mirror image shows no sharp ghost copies.
struct Interreflection {
  static constexpr int kMaxDiffuseSamples = 64, kMaxGlossySamples = 16;
  int diffuse_samples = 0;  // cosine-weighted hemisphere directions
  int glossy_samples = 0;   // directions in the specular lobe about the mirror direction
  unsigned seed = 1;
  bool on() const { return diffuse_samples > 0 || glossy_samples > 0; }
};

class Scene {
 public:
  static constexpr int kMaxSeams = 16;

  // kInvalidArgument for a gap on a box or an unbounded plane, or a gap
  // curve bent tighter than its width.
  Status Add(const Primitive& p);
  // kInvalidArgument when the seam's objects do not exist (add them first)
  // or do not fit its source (gap_of: a plane or cylinder with a gap;
  // intersection: two different cylinders); kResourceExhausted beyond kMaxSeams.
  Status AddSeam(const SeamTruth& seam);
  int size() const { return count_; }
  const Primitive& object(int i) const { return objects_[i]; }
  int seam_count() const { return seam_count_; }
  const SeamTruth& seam(int i) const { return seams_[i]; }
  bool has_gaps() const { return gap_count_ > 0; }
  // kInvalidArgument for a negative ambient or glow power.
  Status SetEnvironment(const Environment& environment);
  const Environment& environment() const { return environment_; }
  // kInvalidArgument for sample counts outside 0..kMax*Samples.
  Status SetInterreflection(const Interreflection& interreflection);
  const Interreflection& interreflection() const { return interreflection_; }

  // Nearest hit with t in (t_min, t_max); dir must be unit length.
  bool Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min, double t_max,
                 Hit* hit) const;
  // True when the ray meets a surface with a gap (the gap ignored) at t in
  // (0, t_max] within margin_per_mm * t of the gap's edge: the renderer
  // integrates such pixels over their area.
  bool NearGap(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_max,
               double margin_per_mm) const;

 private:
  std::array<Primitive, limits::kMaxSceneObjects> objects_;
  std::array<Eigen::Isometry3d, limits::kMaxSceneObjects> inverse_;
  std::array<SeamTruth, kMaxSeams> seams_;
  Environment environment_;
  Interreflection interreflection_;
  int count_ = 0, seam_count_ = 0, gap_count_ = 0;
};

}  // namespace seamhead::sim
