#include "firmware/web/web_scan.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "algo/point_grid.h"
#include "algo/sssd.h"
#include "firmware/result/ply.h"
#include "firmware/web/jpeg.h"

namespace seamhead::fw {

namespace {
constexpr int kJpegQuality = 85;

struct Rgb {
  std::uint8_t r, g, b;
};
constexpr Rgb kPlaneColour{70, 200, 255}, kCylinderColour{255, 160, 40}, kQuadricColour{230, 90, 230},
    kUnfittedColour{150, 150, 150}, kSeamColour{255, 230, 0};

Rgb TypeColour(Primitive::Type t) {
  switch (t) {
    case Primitive::Type::kPlane: return kPlaneColour;
    case Primitive::Type::kCylinder: return kCylinderColour;
    case Primitive::Type::kQuadric: return kQuadricColour;
  }
  return kUnfittedColour;
}

// False colour from blue (far: small disparity) through green and yellow to red (near).
Rgb Ramp(double t) {
  static constexpr Rgb stops[] = {{30, 40, 160}, {0, 170, 230}, {40, 200, 80}, {250, 220, 30}, {230, 40, 30}};
  t = std::clamp(t, 0.0, 1.0) * 4;
  const int i = std::min(3, static_cast<int>(t));
  const double f = t - i;
  auto mix = [&](std::uint8_t a, std::uint8_t b) { return static_cast<std::uint8_t>(a + f * (b - a) + 0.5); };
  return {mix(stops[i].r, stops[i + 1].r), mix(stops[i].g, stops[i + 1].g), mix(stops[i].b, stops[i + 1].b)};
}

// A gray image at 1/scale: the mean of each scale x scale block.
std::vector<std::uint8_t> Downscale(const std::vector<std::uint8_t>& gray, int width, int height, int scale) {
  const int ow = width / scale, oh = height / scale;
  std::vector<std::uint8_t> out(static_cast<std::size_t>(ow) * oh);
  for (int y = 0; y < oh; ++y)
    for (int x = 0; x < ow; ++x) {
      int sum = 0;
      for (int dy = 0; dy < scale; ++dy)
        for (int dx = 0; dx < scale; ++dx) sum += gray[static_cast<std::size_t>(y * scale + dy) * width + x * scale + dx];
      out[static_cast<std::size_t>(y) * ow + x] = static_cast<std::uint8_t>(sum / (scale * scale));
    }
  return out;
}

class Canvas {
 public:
  Canvas(int w, int h) : w_(w), h_(h), px_(static_cast<std::size_t>(w) * h * 3) {}
  int width() const { return w_; }
  int height() const { return h_; }
  std::vector<std::uint8_t>& pixels() { return px_; }
  void Set(int x, int y, Rgb c) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
    std::uint8_t* p = &px_[(static_cast<std::size_t>(y) * w_ + x) * 3];
    p[0] = c.r;
    p[1] = c.g;
    p[2] = c.b;
  }
  // A line `thick` px wide (DDA), clipped to the canvas.
  void Line(Eigen::Vector2d a, Eigen::Vector2d b, Rgb c, int thick) {
    const double len = (b - a).norm();
    if (!std::isfinite(len) || len > 4.0 * (w_ + h_)) return;  // a projection far off the image
    const int n = std::max(1, static_cast<int>(std::ceil(len)));
    for (int i = 0; i <= n; ++i) {
      const Eigen::Vector2d p = a + (b - a) * (static_cast<double>(i) / n);
      const int x = static_cast<int>(std::lround(p.x())), y = static_cast<int>(std::lround(p.y()));
      for (int dy = 0; dy < thick; ++dy)
        for (int dx = 0; dx < thick; ++dx) Set(x + dx - thick / 2, y + dy - thick / 2, c);
    }
  }

 private:
  int w_, h_;
  std::vector<std::uint8_t> px_;
};
}  // namespace

Result<std::shared_ptr<WebScan>> WebScan::Build(const ScanSnapshot& s, const std::string& source) {
  if (s.serial == 0 || s.width < 1 || s.height < 1)
    return Status::Error(Code::kFailedPrecondition, "web: empty snapshot");
  std::shared_ptr<WebScan> w(new WebScan());
  const std::size_t n = static_cast<std::size_t>(s.width) * s.height;
  w->report_ = s.report;
  w->width_ = s.width;
  w->height_ = s.height;
  w->left_.assign(s.left.data(), s.left.data() + n);
  w->right_.assign(s.right.data(), s.right.data() + n);
  w->disparity_.assign(s.disparity.data(), s.disparity.data() + n);
  if (s.has_labels) w->labels_.assign(s.labels.data(), s.labels.data() + n);
  w->primitives_.assign(s.primitives.begin(), s.primitives.begin() + s.primitive_count);
  SH_TRY(w->seams_.Configure(std::max(1, s.seams.used())));
  SH_TRY(w->seams_.CopyFrom(s.seams));
  w->rect_ = s.rect;
  w->robot_from_rect_ = s.robot_from_rect;
  w->rect_from_robot_ = s.robot_from_rect.inverse();
  w->min_disparity_ = s.min_disparity;
  w->num_disparities_ = s.num_disparities;
  w->mesh_enabled_ = s.mesh_enabled;
  w->mesh_config_ = s.mesh;

  w->source_ = source;
  w->fit_up_.taught_points = s.taught_points;
  w->fit_up_.taught_file = s.taught_file.data();
  w->fit_up_.min_gap_mm = s.min_gap_mm;
  w->fit_up_.max_gap_mm = s.max_gap_mm;
  w->fit_up_.max_mismatch_mm = s.max_mismatch_mm;
  w->fit_up_.max_deviation_mm = s.max_deviation_mm;
  w->pattern_frames_ = s.pattern_frames;
  return w;
}

Status WebScan::EnsurePointsLocked() const {
  if (have_points_) return Status::Ok();
  // The points, as the pipeline made them: from the final disparity, coloured by the uniform image.
  const std::size_t n = static_cast<std::size_t>(width_) * height_;
  xyz_.resize(3 * n);
  gray_.resize(n);
  pixel_.resize(n);
  points_ = PointBuffer{xyz_.data(), gray_.data(), pixel_.data(), static_cast<int>(n), 0};
  const ImageView<const float> disparity{disparity_.data(), width_, height_, width_};
  SH_TRY(DisparityToPoints(disparity, left(), rect_.Q, robot_from_rect_, &points_));
  grid_.resize(3 * n);
  SH_TRY(ScatterToGrid(points_, width_, height_, grid_.data()));
  have_points_ = true;
  return Status::Ok();
}

Bytes WebScan::ResultJsonBytes() const {
  Result<Bytes> b = Cached("result.json", [&]() -> Result<std::string> {
    ResultInputs in;
    in.report = &report_;
    in.disparity = ImageView<const float>{disparity_.data(), width_, height_, width_};
    in.Q = rect_.Q;
    in.width = width_;
    in.height = height_;
    in.pattern_frames = pattern_frames_;
    in.min_disparity = min_disparity_;
    in.num_disparities = num_disparities_;
    in.primitives = primitives_;
    in.seams = &seams_;
    in.fit_up = &fit_up_;
    return ResultJson(in, source_).dump(2) + "\n";
  });
  return *b;  // cannot fail
}

std::optional<Eigen::Vector2d> WebScan::ProjectLeft(const Eigen::Vector3d& robot_mm) const {
  const Eigen::Vector4d r = rect_from_robot_ * robot_mm.homogeneous();
  if (!(r.z() > 1e-6)) return std::nullopt;
  const Eigen::Vector3d p = rect_.P1 * r;
  return Eigen::Vector2d(p.x() / p.z(), p.y() / p.z());
}

std::optional<Eigen::Vector2d> WebScan::ProjectRight(const Eigen::Vector3d& robot_mm) const {
  const Eigen::Vector4d r = rect_from_robot_ * robot_mm.homogeneous();
  if (!(r.z() > 1e-6)) return std::nullopt;
  const Eigen::Vector3d p = rect_.P2 * r;
  return Eigen::Vector2d(p.x() / p.z(), p.y() / p.z());
}

Result<Bytes> WebScan::Cached(const std::string& key, const std::function<Result<std::string>()>& make) const {
  std::lock_guard lock(mu_);
  if (auto it = cache_.find(key); it != cache_.end()) return it->second;
  Result<std::string> made = make();
  if (!made.ok()) return made.status();
  Bytes b = std::make_shared<const std::string>(std::move(*made));
  cache_[key] = b;
  return b;
}

std::vector<std::uint8_t> WebScan::Overlay(Image2D image, int scale) const {
  const int ow = width_ / scale, oh = height_ / scale;
  const std::vector<std::uint8_t> gray = Downscale(image == Image2D::kLeft ? left_ : right_, width_, height_, scale);
  Canvas c(ow, oh);
  for (int y = 0; y < oh; ++y)
    for (int x = 0; x < ow; ++x) {
      const std::uint8_t v = gray[static_cast<std::size_t>(y) * ow + x];
      c.Set(x, y, {v, v, v});
    }
  auto project = [&](const Eigen::Vector3d& p) {
    return image == Image2D::kLeft ? ProjectLeft(p) : ProjectRight(p);
  };
  // Where two segmented surfaces meet (left image: the labels live on its grid), in the colour of the
  // first one's primitive. Edges toward unlabelled pixels are not drawn: small holes would speckle
  // the image; a plane's outline is drawn from its rectangle below.
  if (image == Image2D::kLeft && !labels_.empty()) {
    int max_label = 0;
    for (const Primitive& p : primitives_) max_label = std::max(max_label, p.region);
    std::vector<Rgb> colour(static_cast<std::size_t>(max_label) + 1, kUnfittedColour);
    for (const Primitive& p : primitives_)
      if (p.region >= 0) colour[static_cast<std::size_t>(p.region)] = TypeColour(p.type);
    auto label = [&](int x, int y) { return labels_[static_cast<std::size_t>(y) * width_ + x]; };
    auto colour_of = [&](int l) {
      return l >= 0 && l < static_cast<int>(colour.size()) ? colour[static_cast<std::size_t>(l)] : kUnfittedColour;
    };
    for (int y = 0; y + 1 < oh; ++y)
      for (int x = 0; x + 1 < ow; ++x) {
        const int X = x * scale, Y = y * scale;
        const int l = label(X, Y), r = label(X + scale, Y), d = label(X, Y + scale);
        if (l > 0 && ((r > 0 && r != l) || (d > 0 && d != l))) c.Set(x, y, colour_of(l));
      }
  }
  const double s = 1.0 / scale;
  // Primitives: a plane's rectangle, a cylinder's axis.
  for (const Primitive& p : primitives_) {
    if (p.type == Primitive::Type::kPlane) {
      for (int i = 0; i < 4; ++i) {
        const auto a = project(p.corners_mm[i]), b = project(p.corners_mm[(i + 1) % 4]);
        if (a && b) c.Line(*a * s, *b * s, kPlaneColour, 2);
      }
    } else if (p.type == Primitive::Type::kCylinder) {
      const Eigen::Vector3d h = p.axis_dir * (p.length_mm / 2);
      const auto a = project(p.axis_point_mm - h), b = project(p.axis_point_mm + h);
      if (a && b) c.Line(*a * s, *b * s, kCylinderColour, 2);
    }
  }
  // Seams: the path.
  for (const Seam& seam : seams_.seams()) {
    bool have_last = false;
    Eigen::Vector2d last = Eigen::Vector2d::Zero();
    for (const SeamPathPoint& q : seams_.points(seam)) {
      const auto p = project(q.position_mm);
      if (p && have_last) c.Line(last * s, *p * s, kSeamColour, 3);
      have_last = p.has_value();
      if (p) last = *p;
    }
  }
  return std::move(c.pixels());
}

Result<Bytes> WebScan::Jpeg(Image2D image, int scale, bool overlay) const {
  if (scale != 1 && scale != 2 && scale != 4)
    return Status::Error(Code::kOutOfRange, "scale %d: give 1, 2 or 4", scale);
  const char* names[] = {"left", "right", "disparity"};
  const std::string key = std::string("jpeg/") + names[static_cast<int>(image)] + "/" + std::to_string(scale) +
                          (overlay && image != Image2D::kDisparity ? "/o" : "");
  return Cached(key, [&]() -> Result<std::string> {
    const int ow = width_ / scale, oh = height_ / scale;
    if (image == Image2D::kDisparity) {
      // The colour range spans the 2nd to the 98th percentile of the measured disparities (a histogram
      // over the search range, 1/8 px bins): a few outliers do not flatten the workpiece into one colour.
      const double d0 = min_disparity_, bin = 0.125;
      const int bins = std::max(1, static_cast<int>((num_disparities_ + 1) / bin));
      std::vector<int> histogram(static_cast<std::size_t>(bins), 0);
      int valid = 0;
      for (int y = 0; y < oh; ++y)
        for (int x = 0; x < ow; ++x)
          if (const float d = disparity_[static_cast<std::size_t>(y * scale) * width_ + x * scale]; IsValidDisparity(d)) {
            ++histogram[static_cast<std::size_t>(std::clamp(static_cast<int>((d - d0) / bin), 0, bins - 1))];
            ++valid;
          }
      float lo = static_cast<float>(d0), hi = static_cast<float>(d0 + num_disparities_);
      for (int i = 0, seen = 0; i < bins && valid > 0; ++i) {
        const int before = seen;
        seen += histogram[static_cast<std::size_t>(i)];
        if (before <= 0.02 * valid && seen > 0.02 * valid) lo = static_cast<float>(d0 + i * bin);
        if (before <= 0.98 * valid && seen > 0.98 * valid) hi = static_cast<float>(d0 + (i + 1) * bin);
      }
      std::vector<std::uint8_t> rgb(static_cast<std::size_t>(ow) * oh * 3, 0);
      const double span = hi > lo ? hi - lo : 1.0;
      for (int y = 0; y < oh; ++y)
        for (int x = 0; x < ow; ++x) {
          const float d = disparity_[static_cast<std::size_t>(y * scale) * width_ + x * scale];
          if (!IsValidDisparity(d)) continue;
          const Rgb c = Ramp((d - lo) / span);
          std::uint8_t* p = &rgb[(static_cast<std::size_t>(y) * ow + x) * 3];
          p[0] = c.r, p[1] = c.g, p[2] = c.b;
        }
      return EncodeJpeg(rgb.data(), ow, oh, 3, kJpegQuality);
    }
    if (overlay) {
      const std::vector<std::uint8_t> rgb = Overlay(image, scale);
      return EncodeJpeg(rgb.data(), ow, oh, 3, kJpegQuality);
    }
    const std::vector<std::uint8_t> g = Downscale(image == Image2D::kLeft ? left_ : right_, width_, height_, scale);
    return EncodeJpeg(g.data(), ow, oh, 1, kJpegQuality);
  });
}

namespace {
void Put32(std::string* out, std::uint32_t v) {
  char b[4];
  std::memcpy(b, &v, 4);  // little-endian hosts only (x86-64, arm64)
  out->append(b, 4);
}
}  // namespace

Bytes WebScan::CloudBin(int step) const {
  step = std::clamp(step, 1, 16);
  Result<Bytes> b = Cached("cloud/" + std::to_string(step), [&]() -> Result<std::string> {
    SH_TRY(EnsurePointsLocked());
    std::vector<int> keep;
    for (int i = 0; i < points_.count; ++i) {
      const int px = points_.pixel[i];
      if ((px % width_) % step == 0 && (px / width_) % step == 0) keep.push_back(i);
    }
    std::string out = "SHC1";
    Put32(&out, static_cast<std::uint32_t>(keep.size()));
    out.reserve(8 + keep.size() * 13 + 4);
    for (int i : keep) out.append(reinterpret_cast<const char*>(&points_.xyz[3 * i]), 12);
    for (int i : keep) out.push_back(static_cast<char>(points_.gray[i]));
    while (out.size() % 4) out.push_back('\0');
    return out;
  });
  return b.ok() ? *b : std::make_shared<const std::string>("SHC1\0\0\0\0", 8);  // no points: an empty cloud
}

Result<std::shared_ptr<GridMesher>> WebScan::Mesh(int step) const {
  // Called with mu_ held (from Cached).
  if (!mesh_enabled_) return Status::Error(Code::kNotFound, "scan %u: the mesh is off in this job", scan_id());
  if (auto it = meshes_.find(step); it != meshes_.end()) return it->second;
  SH_TRY(EnsurePointsLocked());
  auto m = std::make_shared<GridMesher>();
  SH_TRY(m->Configure(width_, height_));
  MeshConfig c = mesh_config_;
  c.step = step;
  SH_TRY(m->Build(PointGrid{grid_.data(), width_, height_}, c));
  meshes_[step] = m;
  return m;
}

Result<Bytes> WebScan::MeshBin(int step) const {
  step = std::clamp(step, 1, 16);
  const int s = std::max(step, mesh_config_.step);
  return Cached("mesh/" + std::to_string(s), [&]() -> Result<std::string> {
    SH_ASSIGN_OR_RETURN(std::shared_ptr<GridMesher> m, Mesh(s));
    std::string out = "SHM1";
    Put32(&out, static_cast<std::uint32_t>(m->vertex_count()));
    Put32(&out, static_cast<std::uint32_t>(m->face_count()));
    out.append(reinterpret_cast<const char*>(m->vertices()), 12 * static_cast<std::size_t>(m->vertex_count()));
    out.append(reinterpret_cast<const char*>(m->faces()), 12 * static_cast<std::size_t>(m->face_count()));
    return out;
  });
}

Bytes WebScan::CloudPly() const {
  Result<Bytes> b = Cached("cloud.ply", [&]() -> Result<std::string> {
    SH_TRY(EnsurePointsLocked());
    return PlyBytes(points_);
  });
  return b.ok() ? *b : std::make_shared<const std::string>(PlyBytes(PointBuffer{}));
}

Result<Bytes> WebScan::MeshPly() const {
  return Cached("mesh.ply", [&]() -> Result<std::string> {
    SH_ASSIGN_OR_RETURN(std::shared_ptr<GridMesher> m, Mesh(mesh_config_.step));
    return MeshPlyBytes(*m);
  });
}

}  // namespace seamhead::fw
