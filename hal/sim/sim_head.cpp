#include "hal/sim/sim_head.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "algo/random.h"
#include "config/limits.h"

namespace seamhead::sim {
namespace {

// Separable Gaussian blur of a float image in place (tmp is scratch).
void GaussianBlur(ImageView<float> img, ImageView<float> tmp, double sigma) {
  if (sigma <= 0.05) return;
  constexpr int kMaxRadius = 12;
  const int radius = std::min(kMaxRadius, static_cast<int>(std::ceil(3.0 * sigma)));
  float k[2 * kMaxRadius + 1];
  double sum = 0;
  for (int i = -radius; i <= radius; ++i) sum += k[i + radius] = std::exp(-0.5 * i * i / (sigma * sigma));
  for (int i = 0; i <= 2 * radius; ++i) k[i] = static_cast<float>(k[i] / sum);
  const int w = img.width, h = img.height;
  for (int y = 0; y < h; ++y) {
    const float* s = img.row(y);
    float* d = tmp.row(y);
    for (int x = 0; x < w; ++x) {
      float acc = 0;
      for (int i = -radius; i <= radius; ++i) acc += k[i + radius] * s[std::clamp(x + i, 0, w - 1)];
      d[x] = acc;
    }
  }
  for (int y = 0; y < h; ++y) {
    float* d = img.row(y);
    for (int x = 0; x < w; ++x) d[x] = 0;
    for (int i = -radius; i <= radius; ++i) {
      const float* s = tmp.row(std::clamp(y + i, 0, h - 1));
      const float ki = k[i + radius];
      for (int x = 0; x < w; ++x) d[x] += ki * s[x];
    }
  }
}

// Which face of a primitive a local hit point lies on (see Truth::face).
int FaceOf(const Primitive& prim, const Eigen::Vector3d& local) {
  if (prim.type == Primitive::Type::kBox) {
    int best = 0;
    double best_d = 1e300;
    for (int a = 0; a < 3; ++a)
      for (int sgn = 0; sgn < 2; ++sgn) {
        const double d = std::abs(local[a] - (sgn ? 0.5 : -0.5) * prim.size[a]);
        if (d < best_d) {
          best_d = d;
          best = 2 * a + sgn;
        }
      }
    return best;
  }
  if (prim.type == Primitive::Type::kCylinder) {
    const double half = 0.5 * prim.size.z();
    const double radial = std::hypot(local.x(), local.y());
    if (std::abs(radial - prim.size.x()) <= std::abs(std::abs(local.z()) - half)) return 0;
    return local.z() < 0 ? 1 : 2;
  }
  return 0;
}

}  // namespace

Status SimTrigger::DoSetState(bool active) {
  const bool rising = active && !state_;
  state_ = active;
  if (rising) head_.Expose();
  return Status::Ok();
}

int SimProjector::DoWidth() const {
  return head_.rig_.projector.width;
}
int SimProjector::DoHeight() const {
  return head_.rig_.projector.height;
}
int SimProjector::DoCapacity() const {
  return limits::kMaxPatternFrames;
}
Status SimProjector::DoWaitReady(hal::TimeNs) {
  return Status::Ok();
}

Status SimProjector::DoLoadPatterns(std::span<const Gray8> patterns) {
  if (!head_.configured_) return Status::Error(Code::kFailedPrecondition, "sim projector: not configured");
  const ProjectorModel& pm = head_.rig_.projector;
  const int n = static_cast<int>(patterns.size());
  head_.proj_images_ = std::make_unique<Image<float>[]>(n + 1);
  Image<float> tmp;
  tmp.Allocate(pm.width, pm.height);
  float lut[256];
  for (int v = 0; v < 256; ++v)
    lut[v] = static_cast<float>(pm.black_level + (1.0 - pm.black_level) * std::pow(v / 255.0, pm.gamma));
  for (int i = 0; i <= n; ++i) {
    Image<float>& img = head_.proj_images_[i];
    img.Allocate(pm.width, pm.height);
    for (int y = 0; y < pm.height; ++y) {
      float* d = img.view().row(y);
      for (int x = 0; x < pm.width; ++x) d[x] = i < n ? lut[patterns[i].row(y)[x]] : lut[255];
    }
    GaussianBlur(img.view(), tmp.view(), pm.blur_sigma_px);
  }
  head_.pattern_count_ = n;
  return Status::Ok();
}

Status SimProjector::DoSelect(hal::Illumination what, int index) {
  if (what == hal::Illumination::kPattern && (index < 0 || index >= head_.pattern_count_))
    return Status::Error(Code::kOutOfRange, "sim projector: pattern %d of %d loaded", index,
                         head_.pattern_count_);
  if (what == hal::Illumination::kUniform && !head_.proj_images_)
    return Status::Error(Code::kFailedPrecondition, "sim projector: no patterns loaded");
  head_.selected_ = what;
  head_.selected_index_ = index;
  return Status::Ok();
}

int SimCamera::DoWidth() const {
  return head_.rig_.left.width;
}
int SimCamera::DoHeight() const {
  return head_.rig_.left.height;
}

Status SimCamera::DoStart() {
  if (!head_.configured_) return Status::Error(Code::kFailedPrecondition, "sim camera: not configured");
  head_.started_ = true;
  return Status::Ok();
}

Status SimCamera::DoStop() {
  head_.started_ = false;
  DoFlush();
  return Status::Ok();
}

bool SimCamera::DoStarted() const {
  return head_.started_;
}

Result<hal::StereoFrame> SimCamera::DoAcquire(hal::TimeNs deadline) {
  if (head_.queue_size_ == 0) {
    // Exposures happen on the trigger, so none can arrive while we wait;
    // wait out the deadline as a driver would.
    head_.clock_->SleepUntil(deadline);
    ++head_.counters_.timeouts;
    return Status::Error(Code::kDeadlineExceeded, "sim camera: no frame before the deadline (trigger not fired?)");
  }
  const int slot = head_.queue_[head_.queue_head_];
  head_.queue_head_ = (head_.queue_head_ + 1) % SimHead::kQueueDepth;
  --head_.queue_size_;
  SimHead::Slot& s = head_.slots_[slot];
  s.lent = true;
  ++head_.counters_.frames;
  hal::StereoFrame f;
  f.left = s.left.view();
  f.right = s.right.view();
  f.info = s.info;
  f.buffer = slot;
  return f;
}

Status SimCamera::DoRelease(const hal::StereoFrame& frame) {
  if (frame.buffer >= SimHead::kQueueDepth || !head_.slots_[frame.buffer].lent)
    return Status::Error(Code::kInvalidArgument, "sim camera: buffer %d is not lent", frame.buffer);
  head_.slots_[frame.buffer].lent = false;
  return Status::Ok();
}

int SimCamera::DoFlush() {
  const int n = head_.queue_size_;
  head_.queue_size_ = 0;
  return n;
}

hal::CameraCounters SimCamera::DoCounters() const {
  hal::CameraCounters c = head_.counters_;
  c.dropped = head_.dropped_;
  return c;
}

Status SimHead::Configure(const RigConfig& rig, const Scene& scene) {
  if (rig.left.width != rig.right.width || rig.left.height != rig.right.height)
    return Status::Error(Code::kInvalidArgument, "sim rig: left %dx%d and right %dx%d differ", rig.left.width,
                         rig.left.height, rig.right.width, rig.right.height);
  if (rig.left.width <= 0 || rig.left.width > limits::kMaxImageWidth || rig.left.height <= 0 ||
      rig.left.height > limits::kMaxImageHeight)
    return Status::Error(Code::kOutOfRange, "sim rig: camera size %dx%d", rig.left.width, rig.left.height);
  if (rig.projector.width <= 0 || rig.projector.width > limits::kMaxProjectorWidth ||
      rig.projector.height <= 0 || rig.projector.height > limits::kMaxProjectorHeight)
    return Status::Error(Code::kOutOfRange, "sim rig: projector size %dx%d", rig.projector.width,
                         rig.projector.height);
  rig_ = rig;
  scene_ = scene;
  robot_from_cam_[0] = rig.robot_from_head * rig.head_from_left;
  robot_from_cam_[1] = rig.robot_from_head * rig.head_from_right;
  proj_from_robot_ = (rig.robot_from_head * rig.head_from_projector).inverse();
  proj_centre_ = (rig.robot_from_head * rig.head_from_projector).translation();
  const int w = rig.left.width, h = rig.left.height;
  for (int c = 0; c < 2; ++c) {
    CameraGeom& g = geom_[c];
    const CameraModel& m = c == 0 ? rig.left : rig.right;
    const std::size_t n = static_cast<std::size_t>(w) * h;
    if (!g.px || g.depth.width() != w || g.depth.height() != h) g.px = std::make_unique<PixelGeom[]>(n);
    g.depth.Allocate(w, h);
    const bool same = g.rays && g.model.fx == m.fx && g.model.fy == m.fy && g.model.cx == m.cx &&
                      g.model.cy == m.cy && g.model.k1 == m.k1 && g.model.k2 == m.k2 && g.model.p1 == m.p1 &&
                      g.model.p2 == m.p2 && g.model.k3 == m.k3 && g.model.width == m.width &&
                      g.model.height == m.height;
    if (!same) {  // undistorting every pixel is the slow part: do it once per camera model
      g.rays = std::make_unique<Eigen::Vector3f[]>(n);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          g.rays[static_cast<std::size_t>(y) * w + x] = m.Ray({double(x), double(y)}).cast<float>();
      g.model = m;
    }
    TraceCamera(c);
  }
  for (int c = 0; c < 2; ++c) {
    render_[c].Allocate(w, h);
    blur_tmp_[c].Allocate(w, h);
  }
  for (Slot& s : slots_) {
    s.left.Allocate(w, h);
    s.right.Allocate(w, h);
    s.lent = false;
  }
  queue_size_ = 0;
  // A fixed table of standard normal samples (Box–Muller), indexed at random.
  constexpr int kTable = 1 << 16;
  gauss_table_ = std::make_unique<float[]>(kTable);
  std::uint32_t s = 0x9E3779B9u ^ rig.noise_seed;
  for (int i = 0; i < kTable; i += 2) {
    const double u1 = (XorShift32(s) + 1.0) / 4294967297.0, u2 = XorShift32(s) / 4294967296.0;
    double z0, z1;
    BoxMuller(u1, u2, &z0, &z1);
    gauss_table_[i] = static_cast<float>(z0);
    gauss_table_[i + 1] = static_cast<float>(z1);
  }
  configured_ = true;
  return Status::Ok();
}

bool SimHead::Lit(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double* cos_i, double* dist,
                  Eigen::Vector2d* uv) const {
  const Eigen::Vector3d q = proj_from_robot_ * p;
  if (q.z() <= 1e-6) return false;
  const ProjectorModel& pm = rig_.projector;
  const double u = pm.fx * q.x() / q.z() + pm.cx, v = pm.fy * q.y() / q.z() + pm.cy;
  if (u < 0 || v < 0 || u > pm.width - 1 || v > pm.height - 1) return false;
  const Eigen::Vector3d c = proj_centre_;
  const Eigen::Vector3d to_p = p - c;
  const double d = to_p.norm();
  const Eigen::Vector3d dir = to_p / d;
  const double ci = -n.dot(dir);
  if (ci <= 0) return false;
  if (scene_.Intersect(c, dir, 1e-6, d - 1e-3 - 1e-7 * d, nullptr)) return false;  // shadow
  *cos_i = ci;
  *dist = d;
  *uv = {u, v};
  return true;
}

void SimHead::TraceCamera(int cam) {
  const CameraModel& m = cam == 0 ? rig_.left : rig_.right;
  const Eigen::Isometry3d& T = robot_from_cam_[cam];
  const Eigen::Vector3d origin = T.translation();
  const Radiometry& rad = rig_.radiometry;
  // Radiance coefficients of a surface point hit along dir with the given
  // albedo; false when the projector does not light it.
  const auto shade = [&](const Eigen::Vector3d& dir, const Hit& hit, double albedo, double* k_proj,
                         Eigen::Vector2d* uv) {
    const Material& mat = scene_.object(hit.object).material;
    const Eigen::Vector3d p = origin + hit.t * dir;
    double cos_i = 0, dist = 0;
    if (!Lit(p, hit.normal, &cos_i, &dist, uv)) return false;
    const double falloff = (rad.reference_mm * rad.reference_mm) / (dist * dist);
    const Eigen::Vector3d l = (proj_centre_ - p).normalized();
    const Eigen::Vector3d v = -dir;
    const Eigen::Vector3d hv = (l + v).normalized();
    const double spec = std::pow(std::max(0.0, hit.normal.dot(hv)), mat.shininess);
    *k_proj = falloff * (albedo * cos_i + mat.specular * spec);
    return true;
  };
  for (int y = 0; y < m.height; ++y) {
    for (int x = 0; x < m.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * m.width + x;
      PixelGeom& g = geom_[cam].px[i];
      g = {-1.f, -1.f, 0.f, 0.f};
      geom_[cam].depth.view().at(x, y) = 0.f;
      const Eigen::Vector3d ray = geom_[cam].rays[i].cast<double>();
      const Eigen::Vector3d dir = (T.linear() * ray).normalized();
      Hit hit;
      const bool found = scene_.Intersect(origin, dir, 1e-6, 1e6, &hit);
      if (found) geom_[cam].depth.view().at(x, y) = static_cast<float>(hit.t / ray.norm());
      const Eigen::Vector3d rx =
          (x + 1 < m.width ? geom_[cam].rays[i + 1] : geom_[cam].rays[i]).cast<double>() - ray;
      const Eigen::Vector3d ry =
          (y + 1 < m.height ? geom_[cam].rays[i + m.width] : geom_[cam].rays[i]).cast<double>() - ray;
      // Near the edge of a gap (a seam a few px wide) the pixel integrates
      // 4x4 sub-pixel rays: some see the plate, some what lies behind. The
      // projector coordinate is the lit rays' mean weighted by their share.
      if (scene_.has_gaps() &&
          scene_.NearGap(origin, dir, found ? hit.t : 1e6, 2.0 * std::max(rx.norm(), ry.norm()))) {
        double amb = 0, proj = 0;
        Eigen::Vector2d uv_sum = Eigen::Vector2d::Zero();
        for (int sy = 0; sy < 4; ++sy)
          for (int sx = 0; sx < 4; ++sx) {
            const Eigen::Vector3d sub = ray + ((sx + 0.5) / 4 - 0.5) * rx + ((sy + 0.5) / 4 - 0.5) * ry;
            const Eigen::Vector3d sd = (T.linear() * sub).normalized();
            Hit sh;
            if (!scene_.Intersect(origin, sd, 1e-6, 1e6, &sh)) continue;
            const double albedo = scene_.object(sh.object).material.AlbedoAt(sh.local);
            amb += albedo * rad.ambient;
            double k = 0;
            Eigen::Vector2d uv;
            if (!shade(sd, sh, albedo, &k, &uv)) continue;
            proj += k;
            uv_sum += k * uv;
          }
        g.k_amb = static_cast<float>(amb / 16);
        if (proj > 0) {
          g.u = static_cast<float>(uv_sum.x() / proj);
          g.v = static_cast<float>(uv_sum.y() / proj);
          g.k_proj = static_cast<float>(proj / 16);
        }
        continue;
      }
      if (!found) continue;
      const Material& mat = scene_.object(hit.object).material;
      double albedo = mat.albedo;
      if (mat.checker_mm > 0) {
        // Printed texture: average the albedo over 4x4 sub-pixel rays, as the
        // pixel integrates light over its area.
        const Eigen::Isometry3d inv = scene_.object(hit.object).pose.inverse();
        double sum = 0;
        for (int sy = 0; sy < 4; ++sy)
          for (int sx = 0; sx < 4; ++sx) {
            const Eigen::Vector3d sub = ray + ((sx + 0.5) / 4 - 0.5) * rx + ((sy + 0.5) / 4 - 0.5) * ry;
            const Eigen::Vector3d o = inv * origin, d = inv.linear() * (T.linear() * sub);
            const double t = -o.z() / d.z();  // plane z = 0 in its own frame
            sum += mat.AlbedoAt(o + t * d);
          }
        albedo = sum / 16;
      }
      g.k_amb = static_cast<float>(albedo * rad.ambient);
      double k = 0;
      Eigen::Vector2d uv;
      if (!shade(dir, hit, albedo, &k, &uv)) continue;
      g.u = static_cast<float>(uv.x());
      g.v = static_cast<float>(uv.y());
      g.k_proj = static_cast<float>(k);
    }
  }
}

void SimHead::Render(int cam, std::uint32_t seq, MutableGray8 out) {
  const Radiometry& rad = rig_.radiometry;
  const int w = rig_.left.width, h = rig_.left.height;
  const Image<float>* src = nullptr;
  if (selected_ == hal::Illumination::kPattern) src = &proj_images_[selected_index_];
  if (selected_ == hal::Illumination::kUniform) src = &proj_images_[pattern_count_];
  const float gain = static_cast<float>(rad.gain_dn);
  const float dark = static_cast<float>(rad.dark_dn);
  ImageView<float> img = render_[cam].view();
  const PixelGeom* g = geom_[cam].px.get();
  const int pw = rig_.projector.width, ph = rig_.projector.height;
  for (int y = 0; y < h; ++y) {
    float* r = img.row(y);
    for (int x = 0; x < w; ++x, ++g) {
      float radiance = g->k_amb;
      if (src && g->u >= 0) {
        const int x0 = std::min(static_cast<int>(g->u), pw - 2);
        const int y0 = std::min(static_cast<int>(g->v), ph - 2);
        const float ax = g->u - x0, ay = g->v - y0;
        const float* p0 = src->data() + static_cast<std::size_t>(y0) * pw + x0;
        const float* p1 = p0 + pw;
        const float e = (1 - ay) * ((1 - ax) * p0[0] + ax * p0[1]) + ay * ((1 - ax) * p1[0] + ax * p1[1]);
        radiance += g->k_proj * e;
      }
      r[x] = gain * radiance + dark;
    }
  }
  GaussianBlur(img, blur_tmp_[cam].view(), rad.blur_sigma_px);
  std::uint32_t s = 0x2545F491u ^ (rig_.noise_seed * 2654435761u) ^ (seq * 40503u + cam * 977u + 1u);
  if (s == 0) s = 1;
  const float read2 = static_cast<float>(rad.read_noise_dn * rad.read_noise_dn);
  const float inv_e = static_cast<float>(1.0 / rad.electrons_per_dn);
  for (int y = 0; y < h; ++y) {
    const float* r = img.row(y);
    std::uint8_t* o = out.row(y);
    for (int x = 0; x < w; ++x) {
      const float signal = r[x];
      const float sigma = std::sqrt(read2 + std::max(0.f, signal - dark) * inv_e);
      const float v = signal + sigma * gauss_table_[XorShift32(s) >> 16];
      o[x] = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
  }
}

void SimHead::RenderTask(void* self, int cam) {
  SimHead* h = static_cast<SimHead*>(self);
  h->Render(cam, h->exposing_seq_, cam == 0 ? h->exposing_->left.view() : h->exposing_->right.view());
}

void SimHead::Expose() {
  if (!started_) {
    ++ignored_triggers_;
    return;
  }
  if (stalled_) return;  // injected fault: the sensor delivers nothing
  const std::uint32_t seq = sequence_++;
  // A free buffer: neither queued nor lent. When every buffer is queued the
  // oldest queued pair is overwritten (lost), as in a V4L2 queue; when none
  // can be taken the new frame is lost.
  int slot = -1;
  for (int i = 0; i < kQueueDepth && slot < 0; ++i) {
    bool queued = false;
    for (int k = 0; k < queue_size_; ++k) queued |= queue_[(queue_head_ + k) % kQueueDepth] == i;
    if (!slots_[i].lent && !queued) slot = i;
  }
  if (slot < 0 && queue_size_ > 0) {
    slot = queue_[queue_head_];
    queue_head_ = (queue_head_ + 1) % kQueueDepth;
    --queue_size_;
    ++dropped_;
  }
  if (slot < 0) {
    ++dropped_;
    return;
  }
  Slot& s = slots_[slot];
  exposing_ = &s;
  exposing_seq_ = seq;
  executor_->Run(2, RenderTask, this);
  s.info.sequence = seq;
  s.info.timestamp_ns = static_cast<std::uint64_t>(seq * rig_.radiometry.frame_period_ms * 1e6);
  queue_[(queue_head_ + queue_size_) % kQueueDepth] = slot;
  ++queue_size_;
}

SimHead::Truth SimHead::TraceLeftRay(const Eigen::Vector3d& dir_left) const {
  Truth t;
  const Eigen::Isometry3d& T = robot_from_cam_[0];
  const Eigen::Vector3d origin = T.translation();
  const Eigen::Vector3d dir = (T.linear() * dir_left).normalized();
  Hit hit;
  if (!scene_.Intersect(origin, dir, 1e-6, 1e6, &hit)) return t;
  const Eigen::Vector3d p = origin + hit.t * dir;
  t.hit = true;
  t.point_left = T.inverse() * p;
  t.normal = hit.normal;
  t.object = hit.object;
  t.face = FaceOf(scene_.object(hit.object), hit.local);
  double ci, d;
  Eigen::Vector2d uv;
  t.lit = Lit(p, hit.normal, &ci, &d, &uv);
  // Right camera: inside its image, facing it, and nothing in between.
  const Eigen::Vector3d pr = robot_from_cam_[1].inverse() * p;
  if (pr.z() > 0) {
    const Eigen::Vector2d px = rig_.right.Project(pr);
    const Eigen::Vector3d c = robot_from_cam_[1].translation();
    const double dist = (p - c).norm();
    const Eigen::Vector3d rd = (p - c) / dist;
    t.seen_by_right = px.x() >= 0 && px.y() >= 0 && px.x() <= rig_.right.width - 1 &&
                      px.y() <= rig_.right.height - 1 && hit.normal.dot(rd) < 0 &&
                      !scene_.Intersect(c, rd, 1e-6, dist - 1e-3 - 1e-7 * dist, nullptr);
  }
  return t;
}

}  // namespace seamhead::sim
