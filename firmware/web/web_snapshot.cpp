#include "firmware/web/web_snapshot.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "firmware/engine/scan_engine.h"

namespace seamhead::fw {

Status ScanSnapshot::Configure(int w, int h) {
  if (w < 1 || h < 1 || w > limits::kMaxImageWidth || h > limits::kMaxImageHeight)
    return Status::Error(Code::kInvalidArgument, "web snapshot: image size %dx%d", w, h);
  left.Allocate(w, h);
  right.Allocate(w, h);
  disparity.Allocate(w, h);
  labels.Allocate(w, h);
  SH_TRY(seams.Configure());
  width = w;
  height = h;
  serial = 0;
  return Status::Ok();
}

namespace {
template <typename T>
void CopyImage(ImageView<const T> from, Image<T>* to) {
  for (int y = 0; y < from.height; ++y)
    std::memcpy(to->data() + static_cast<std::size_t>(y) * to->width(), from.row(y), sizeof(T) * from.width);
}
}  // namespace

Status ScanSnapshot::CopyFrom(const ScanReport& r, const ScanEngine& engine) {
  serial = 0;
  const ImageView<const float> d = engine.disparity();
  if (d.width != width || d.height != height)
    return Status::Error(Code::kResourceExhausted, "web snapshot: scan of %dx%d px, made for %dx%d", d.width,
                         d.height, width, height);
  report = r;
  const FramePlan& plan = engine.plan();
  const int uniform = plan.Find(hal::Illumination::kUniform);
  CopyImage(engine.rectified(uniform >= 0 ? uniform : 0, 0), &left);
  has_right = true;
  CopyImage(engine.rectified(uniform >= 0 ? uniform : 0, 1), &right);
  CopyImage(d, &disparity);
  const ImageView<const std::int32_t> l = engine.pipeline().labels();
  has_labels = l.width == width && l.height == height;
  if (has_labels) CopyImage(l, &labels);
  const std::span<const Primitive> p = engine.primitives();
  primitive_count = static_cast<int>(std::min<std::size_t>(p.size(), primitives.size()));
  std::copy_n(p.begin(), primitive_count, primitives.begin());
  if (!seams.CopyFrom(engine.pipeline().seams()).ok()) seams.clear();  // cannot happen: same capacity
  rect = engine.rectification();
  robot_from_rect = engine.robot_from_rect();
  pattern_frames = plan.patterns();
  min_disparity = engine.matcher_config().min_disparity;
  num_disparities = engine.matcher_config().num_disparities;
  const ScanConfig& c = engine.config();
  mesh_enabled = c.mesh_enabled;
  mesh = engine.pipeline().mesh_config();
  taught_points = c.fit_up.taught_points;
  min_gap_mm = c.fit_up.min_gap_mm;
  max_gap_mm = c.fit_up.max_gap_mm;
  max_mismatch_mm = c.fit_up.max_mismatch_mm;
  max_deviation_mm = c.fit_up.max_deviation_mm;
  const std::size_t n = std::min(c.fit_up.taught_file.size(), taught_file.size() - 1);
  std::memcpy(taught_file.data(), c.fit_up.taught_file.data(), n);
  taught_file[n] = '\0';
  return Status::Ok();
}

Status SnapshotExchange::Configure(int width, int height) {
  for (ScanSnapshot& s : slots_) SH_TRY(s.Configure(width, height));
  back_ = 0;
  front_ = 1;
  middle_.store(2);
  serial_ = 0;
  return Status::Ok();
}

void SnapshotExchange::Publish() {
  slots_[back_].serial = ++serial_;
  // Hand the filled slot over; take back the one in between (read or not: a newer one replaces it).
  const int previous = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel);
  back_ = previous & ~kFresh;
}

const ScanSnapshot* SnapshotExchange::TakeLatest() {
  if (!(middle_.load(std::memory_order_acquire) & kFresh)) return nullptr;
  const int latest = middle_.exchange(front_, std::memory_order_acq_rel);
  front_ = latest & ~kFresh;
  return &slots_[front_];
}

}  // namespace seamhead::fw
