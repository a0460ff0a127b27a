#include "hal/sim/sim_head.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "algo/core/clones.h"
#include "algo/random.h"
#include "config/limits.h"

namespace seamhead::sim {
namespace {

// Separable Gaussian blur of a float image in place (tmp is scratch).
// Both passes run tap by tap over whole rows (they vectorize; AVX2 where the
// CPU has it), each output summing its taps in the same order as a per-pixel
// loop would: the same bits either way.
SH_CLONES void GaussianBlur(ImageView<float> img, ImageView<float> tmp, double sigma) {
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
    for (int x = 0; x < w; ++x) d[x] = 0;
    for (int i = -radius; i <= radius; ++i) {
      const float ki = k[i + radius];
      // x + i inside the row for x in [lo, hi); the border repeats its pixel.
      const int lo = std::clamp(-i, 0, w), hi = std::clamp(w - i, lo, w);
      for (int x = 0; x < lo; ++x) d[x] += ki * s[0];
      for (int x = lo; x < hi; ++x) d[x] += ki * s[x + i];
      for (int x = hi; x < w; ++x) d[x] += ki * s[w - 1];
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

// Bilinear lookup of a projector image (pw x ph floats) at (u, v), inside the image.
inline float Bilinear(const float* img, int pw, int ph, float u, float v) {
  const int x0 = std::min(static_cast<int>(u), pw - 2);
  const int y0 = std::min(static_cast<int>(v), ph - 2);
  const float ax = u - x0, ay = v - y0;
  const float* p0 = img + static_cast<std::size_t>(y0) * pw + x0;
  const float* p1 = p0 + pw;
  return (1 - ay) * ((1 - ax) * p0[0] + ax * p0[1]) + ay * ((1 - ax) * p1[0] + ax * p1[1]);
}

// Base-2 radical inverse of i (van der Corput), in [0, 1).
double RadicalInverse2(std::uint32_t i) {
  double inv = 0, f = 0.5;
  for (; i; i >>= 1, f *= 0.5)
    if (i & 1) inv += f;
  return inv;
}

// n stratified points of [0, 1)^2 (a Hammersley set) shifted modulo 1 by a
// random offset drawn from rng (Cranley-Patterson rotation).
template <std::size_t N>
void StratifiedSamples(int n, Lcg& rng, std::array<Eigen::Vector2d, N>* out) {
  const double sx = (rng.Next() >> 8) / 16777216.0, sy = (rng.Next() >> 8) / 16777216.0;
  for (int k = 0; k < n; ++k) {
    const double a = (k + 0.5) / n + sx, b = RadicalInverse2(static_cast<std::uint32_t>(k)) + sy;
    (*out)[k] = {a - std::floor(a), b - std::floor(b)};
  }
}

bool SameLens(const TrueLens& a, const TrueLens& b) {
  const CameraModel &m = a.model, &n = b.model;
  const ExtraDistortion &e = a.extra, &f = b.extra;
  return m.fx == n.fx && m.fy == n.fy && m.cx == n.cx && m.cy == n.cy && m.k1 == n.k1 && m.k2 == n.k2 &&
         m.p1 == n.p1 && m.p2 == n.p2 && m.k3 == n.k3 && m.width == n.width && m.height == n.height &&
         e.k4 == f.k4 && e.s1 == f.s1 && e.s2 == f.s2 && e.s3 == f.s3 && e.s4 == f.s4;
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
  const SimHead::BlurLevels& levels = head_.proj_blur_;
  const int n = static_cast<int>(patterns.size());
  head_.proj_images_ = std::make_unique<Image<float>[]>((n + 1) * levels.count);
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
    GaussianBlur(img.view(), tmp.view(), levels.sigma[0]);
    // Defocus: each further level blurs the one before by the sigma still missing.
    for (int l = 1; l < levels.count; ++l) {
      const Image<float>& prev = head_.proj_images_[(l - 1) * (n + 1) + i];
      Image<float>& next = head_.proj_images_[l * (n + 1) + i];
      next.Allocate(pm.width, pm.height);
      std::memcpy(next.data(), prev.data(), prev.size() * sizeof(float));
      const double a = levels.sigma[l - 1], b = levels.sigma[l];
      GaussianBlur(next.view(), tmp.view(), std::sqrt(b * b - a * a));
    }
  }
  head_.loaded_blur_ = levels;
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
  for (const Defocus* d : {&rig.projector.defocus, &rig.radiometry.defocus})
    if (d->on() && !(d->focus_mm > 0))
      return Status::Error(Code::kInvalidArgument, "sim rig: defocus without a positive focus_mm (%g)",
                           d->focus_mm);
  rig_ = rig;
  scene_ = scene;
  robot_from_cam_[0] = rig.robot_from_head * rig.head_from_left;
  robot_from_cam_[1] = rig.robot_from_head * rig.head_from_right;
  proj_from_robot_ = (rig.robot_from_head * rig.head_from_projector).inverse();
  proj_centre_ = (rig.robot_from_head * rig.head_from_projector).translation();
  const Interreflection& ir = scene.interreflection();
  Lcg rng(0x5EED5EEDu ^ (ir.seed * 2654435761u));
  StratifiedSamples(ir.diffuse_samples, rng, &diffuse_samples_);
  StratifiedSamples(ir.glossy_samples, rng, &glossy_samples_);
  const int w = rig.left.width, h = rig.left.height;
  for (int c = 0; c < 2; ++c) {
    CameraGeom& g = geom_[c];
    const TrueLens lens = rig.lens(c);
    const std::size_t n = static_cast<std::size_t>(w) * h;
    if (!g.px || g.depth.width() != w || g.depth.height() != h) g.px = std::make_unique<PixelGeom[]>(n);
    g.depth.Allocate(w, h);
    if (!g.rays || !SameLens(g.lens, lens)) {  // undistorting every pixel is the slow part: once per lens
      g.rays = std::make_unique<Eigen::Vector3f[]>(n);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          g.rays[static_cast<std::size_t>(y) * w + x] = lens.Ray({double(x), double(y)}).cast<float>();
      g.lens = lens;
    }
    // The optional effects' per-pixel tables, released when off.
    g.proj_level = Image<float>();
    g.cam_level = Image<float>();
    if (rig.projector.defocus.on()) g.proj_level.Allocate(w, h);
    if (rig.radiometry.defocus.on()) g.cam_level.Allocate(w, h);
    if (ir.on()) {
      g.tap_start = std::make_unique<std::uint32_t[]>(n + 1);
    } else {
      g.tap_start.reset();
      std::vector<Tap>().swap(g.taps);
    }
    TraceCamera(c);
  }
  ChooseBlurLevels();
  if (proj_images_ && !(loaded_blur_ == proj_blur_)) {
    // Patterns blurred for other projector levels: gone, to be loaded again.
    proj_images_.reset();
    pattern_count_ = 0;
    selected_ = hal::Illumination::kDark;
  }
  for (int c = 0; c < 2; ++c) {
    render_[c].Allocate(w, h);
    blur_tmp_[c].Allocate(w, h);
    for (int l = 0; l + 1 < kMaxBlurLevels; ++l) {
      if (l + 1 < cam_blur_.count)
        cam_levels_[c][l].Allocate(w, h);
      else
        cam_levels_[c][l] = Image<float>();
    }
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

SimHead::BlurLevels SimHead::BlurLevels::Spanning(double lo, double hi) {
  constexpr double kStepPx = 0.5;  // sigma between neighbouring levels, at most (up to kMaxBlurLevels)
  BlurLevels b;
  b.sigma[0] = lo;
  if (!(hi - lo > 0.05)) return b;
  b.count = std::clamp(1 + static_cast<int>(std::ceil((hi - lo) / kStepPx)), 2, kMaxBlurLevels);
  for (int l = 1; l < b.count; ++l) b.sigma[l] = lo + l * (hi - lo) / (b.count - 1);
  return b;
}

float SimHead::BlurLevels::Coordinate(double s) const {
  if (count == 1) return 0.f;
  s = std::clamp(s, sigma[0], sigma[count - 1]);
  int l = 0;
  while (l < count - 2 && s > sigma[l + 1]) ++l;
  const double a = sigma[l] * sigma[l], b = sigma[l + 1] * sigma[l + 1];
  return static_cast<float>(l + (s * s - a) / (b - a));
}

void SimHead::ChooseBlurLevels() {
  const auto choose = [&](const Defocus& d, double sigma0, bool with_taps, Image<float> CameraGeom::*table) {
    if (!d.on()) {
      BlurLevels b;
      b.sigma[0] = sigma0;
      return b;
    }
    double lo = INFINITY, hi = -INFINITY;
    const auto extend = [&](float s) {
      if (s < 0) return;  // not looked up
      lo = std::min<double>(lo, s);
      hi = std::max<double>(hi, s);
    };
    for (const CameraGeom& g : geom_) {
      const Image<float>& t = g.*table;
      for (std::size_t i = 0; i < t.size(); ++i) extend(t.data()[i]);
      if (with_taps)
        for (const Tap& tap : g.taps) extend(tap.level);
    }
    if (lo > hi) lo = hi = sigma0;  // nothing lit or hit
    const BlurLevels b = BlurLevels::Spanning(lo, hi);
    for (CameraGeom& g : geom_) {
      Image<float>& t = g.*table;
      for (std::size_t i = 0; i < t.size(); ++i) t.data()[i] = b.Coordinate(std::max(0.f, t.data()[i]));
      if (with_taps)
        for (Tap& tap : g.taps) tap.level = b.Coordinate(tap.level);
    }
    return b;
  };
  proj_blur_ = choose(rig_.projector.defocus, rig_.projector.blur_sigma_px, true, &CameraGeom::proj_level);
  cam_blur_ = choose(rig_.radiometry.defocus, rig_.radiometry.blur_sigma_px, false, &CameraGeom::cam_level);
}

SimHead::Effects SimHead::effects() const {
  Effects e;
  e.taps = geom_[0].taps.size() + geom_[1].taps.size();
  e.glow = scene_.environment().glow;
  e.ambient_override = scene_.environment().ambient.has_value();
  e.projector_blur_levels = proj_blur_.count;
  e.camera_blur_levels = cam_blur_.count;
  e.lens_beyond_model = rig_.left_extra.any() || rig_.right_extra.any();
  return e;
}

void SimHead::Render(int cam, std::uint32_t seq, MutableGray8 out) {
  const Radiometry& rad = rig_.radiometry;
  const int w = rig_.left.width, h = rig_.left.height;
  // The selected projector image at each blur level (none: dark).
  int image = -1;
  if (selected_ == hal::Illumination::kPattern) image = selected_index_;
  if (selected_ == hal::Illumination::kUniform) image = pattern_count_;
  const int levels = proj_blur_.count;
  const float* src[kMaxBlurLevels] = {};
  if (image >= 0)
    for (int l = 0; l < levels; ++l) src[l] = proj_images_[l * (pattern_count_ + 1) + image].data();
  const int pw = rig_.projector.width, ph = rig_.projector.height;
  // Projector radiance at (u, v), level coordinate `level` (projector defocus).
  const auto projected = [&](float u, float v, float level) {
    if (levels == 1) return Bilinear(src[0], pw, ph, u, v);
    const int l = std::min(static_cast<int>(level), levels - 2);
    const float f = level - l;
    return (1 - f) * Bilinear(src[l], pw, ph, u, v) + f * Bilinear(src[l + 1], pw, ph, u, v);
  };
  const float gain = static_cast<float>(rad.gain_dn);
  const float dark = static_cast<float>(rad.dark_dn);
  ImageView<float> img = render_[cam].view();
  const CameraGeom& geom = geom_[cam];
  const PixelGeom* g = geom.px.get();
  const float* proj_level = levels > 1 ? geom.proj_level.data() : nullptr;
  const Tap* taps = geom.taps.data();
  const std::uint32_t* tap_start = geom.tap_start.get();
  for (int y = 0; y < h; ++y) {
    float* r = img.row(y);
    for (int x = 0; x < w; ++x, ++g) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      float radiance = g->k_amb;
      if (image >= 0) {
        if (g->u >= 0) radiance += g->k_proj * projected(g->u, g->v, proj_level ? proj_level[i] : 0.f);
        if (tap_start)
          for (std::uint32_t k = tap_start[i]; k < tap_start[i + 1]; ++k)
            radiance += taps[k].weight * projected(taps[k].u, taps[k].v, taps[k].level);
      }
      r[x] = gain * radiance + dark;
    }
  }
  GaussianBlur(img, blur_tmp_[cam].view(), cam_blur_.sigma[0]);
  if (cam_blur_.count > 1) {
    // Camera defocus: further levels, each the one before blurred by the sigma
    // still missing; then every pixel mixes its two levels.
    const float* level[kMaxBlurLevels] = {img.data};
    for (int l = 1; l < cam_blur_.count; ++l) {
      Image<float>& next = cam_levels_[cam][l - 1];
      std::memcpy(next.data(), level[l - 1], next.size() * sizeof(float));
      const double a = cam_blur_.sigma[l - 1], b = cam_blur_.sigma[l];
      GaussianBlur(next.view(), blur_tmp_[cam].view(), std::sqrt(b * b - a * a));
      level[l] = next.data();
    }
    const float* coord = geom.cam_level.data();
    for (std::size_t i = 0, n = img.size(); i < n; ++i) {
      const int l = std::min(static_cast<int>(coord[i]), cam_blur_.count - 2);
      const float f = coord[i] - l;
      img.data[i] = (1 - f) * level[l][i] + f * level[l + 1][i];
    }
  }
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

}  // namespace seamhead::sim
