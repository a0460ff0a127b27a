#include "algo/seam_features.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

namespace seamhead {

namespace {

constexpr int kRowCap = limits::kMaxSeamRowCandidates;
constexpr double kDegToRad = M_PI / 180.0;

}  // namespace

Status ValidateSeamFeatureConfig(const SeamFeatureConfig& c) {
  SH_TRY(ValidateStructuringElement(c.bottom_hat).WithContext("seam bottom-hat: "));
  SH_TRY(ValidateStructuringElement(c.edge_closing).WithContext("seam edge closing: "));
  SH_TRY(ValidateCannyConfig(c.canny).WithContext("seam: "));
  if (!(c.min_width_px >= 1 && c.max_width_px >= c.min_width_px && c.max_width_px <= 100))
    return Status::Error(Code::kOutOfRange, "seam: gap width [%g, %g] px, need 1 <= min <= max <= 100",
                         c.min_width_px, c.max_width_px);
  if (c.bottom_hat.width <= c.max_width_px && c.bottom_hat.height <= c.max_width_px)
    return Status::Error(Code::kOutOfRange,
                         "seam: bottom-hat element %dx%d must be wider than the widest gap (%g px)",
                         c.bottom_hat.width, c.bottom_hat.height, c.max_width_px);
  if (!(c.max_angle_deg > 0 && c.max_angle_deg <= 80))
    return Status::Error(Code::kOutOfRange, "seam: max_angle_deg %g outside (0, 80]", c.max_angle_deg);
  if (c.min_contrast < 1 || c.min_contrast > 255)
    return Status::Error(Code::kOutOfRange, "seam: min_contrast %d outside [1, 255]", c.min_contrast);
  if (!(c.max_jump_px > 0 && c.max_jump_px <= 50))
    return Status::Error(Code::kOutOfRange, "seam: max_jump_px %g outside (0, 50]", c.max_jump_px);
  if (c.max_gap_rows < 0 || c.max_gap_rows > 100)
    return Status::Error(Code::kOutOfRange, "seam: max_gap_rows %d outside [0, 100]", c.max_gap_rows);
  if (c.min_rows < 3)
    return Status::Error(Code::kOutOfRange, "seam: min_rows %d, need at least 3", c.min_rows);
  if (!(c.smoothing_rows >= 0 && c.smoothing_rows <= 1000))
    return Status::Error(Code::kOutOfRange, "seam: smoothing_rows %g outside [0, 1000]", c.smoothing_rows);
  if (!(c.min_fill >= 0 && c.min_fill <= 1))
    return Status::Error(Code::kOutOfRange, "seam: min_fill %g outside [0, 1]", c.min_fill);
  if (!(c.outlier_px > 0 && c.outlier_px <= 100))
    return Status::Error(Code::kOutOfRange, "seam: outlier_px %g outside (0, 100]", c.outlier_px);
  return Status::Ok();
}

Status SeamPieces2D::Configure(int max_samples) {
  if (max_samples < 1 || max_samples > 1 << 24)
    return Status::Error(Code::kInvalidArgument, "seam pieces: capacity %d samples", max_samples);
  samples_ = std::make_unique<SeamSample2D[]>(max_samples);
  capacity_ = max_samples;
  clear();
  return Status::Ok();
}

SeamSample2D* SeamPieces2D::Append(int first_row, int count) {
  if (!samples_ || count <= 0 || pieces_.full() || used_ + count > capacity_) return nullptr;
  SeamPiece2D p;
  p.first = used_;
  p.count = count;
  p.first_row = first_row;
  (void)pieces_.push_back(p);
  SeamSample2D* s = samples_.get() + used_;
  used_ += count;
  return s;
}

Status SeamDetector2D::Configure(int width, int height, const SeamFeatureConfig& config) {
  SH_TRY(ValidateSeamFeatureConfig(config));
  if (width < 3 || height < 3 || width > limits::kMaxImageWidth || height > limits::kMaxImageHeight)
    return Status::Error(Code::kInvalidArgument, "seam: image size %dx%d outside 3x3 .. %dx%d", width, height,
                         limits::kMaxImageWidth, limits::kMaxImageHeight);
  if (config.min_rows > height)
    return Status::Error(Code::kOutOfRange, "seam: min_rows %d exceeds the image height %d", config.min_rows,
                         height);
  config_ = config;
  width_ = width;
  height_ = height;
  SH_TRY(morphology_.Configure(width, height));
  SH_TRY(canny_.Configure(width, height));
  bottom_hat_.Allocate(width, height);
  edges_.Allocate(width, height);
  closed_.Allocate(width, height);
  const std::size_t cap = static_cast<std::size_t>(height) * kRowCap;
  candidates_ = std::make_unique<Candidate[]>(cap);
  traces_ = std::make_unique<Trace[]>(cap);
  active_ = std::make_unique<int[]>(cap);
  next_active_ = std::make_unique<int[]>(cap);
  order_ = std::make_unique<int[]>(cap);
  row_count_ = std::make_unique<int[]>(height);
  row_edges_ = std::make_unique<int[]>(width);
  t_ = std::make_unique<double[]>(height);
  xl_ = std::make_unique<double[]>(height);
  xr_ = std::make_unique<double[]>(height);
  wt_ = std::make_unique<double[]>(height);
  contrast_ = std::make_unique<double[]>(height);
  SH_TRY(left_.Configure(height));
  SH_TRY(right_.Configure(height));
  return Status::Ok();
}

void SeamDetector2D::FindCandidates(int y, SeamDetectStats* stats) {
  const SeamFeatureConfig& c = config_;
  const int w = width_;
  const std::uint8_t* e = closed_.data() + static_cast<std::size_t>(y) * w;
  const std::uint8_t* b = bottom_hat_.data() + static_cast<std::size_t>(y) * w;
  const std::int16_t* gx = canny_.dx().row(y);
  const std::int16_t* gy = canny_.dy().row(y);
  // Edge pixels of the row: per run of one gradient sign, the pixel with the largest |gx|.
  int n = 0;
  for (int x = 0; x < w;) {
    if (!e[x] || gx[x] == 0) {
      ++x;
      continue;
    }
    const bool rising = gx[x] > 0;
    int best = x;
    for (; x < w && e[x] && gx[x] != 0 && (gx[x] > 0) == rising; ++x)
      if (std::abs(gx[x]) > std::abs(gx[best])) best = x;
    row_edges_[n++] = 2 * best + (rising ? 1 : 0);
  }
  const double cos_max = std::cos(c.max_angle_deg * kDegToRad);
  const int max_row_width = static_cast<int>(std::ceil(c.max_width_px / cos_max)) + 2;
  auto subpixel = [&](int x, int sign) {
    const double g0 = sign * gx[x];
    const double gm = x > 0 ? sign * gx[x - 1] : g0, gp = x + 1 < w ? sign * gx[x + 1] : g0;
    const double den = gm - 2 * g0 + gp;
    double d = den < 0 ? 0.5 * (gm - gp) / den : 0.0;
    d = std::clamp(d, -0.5, 0.5);
    return x + d;
  };
  auto cosine = [&](int x) {
    const double m = std::hypot(static_cast<double>(gx[x]), static_cast<double>(gy[x]));
    return m > 0 ? std::abs(gx[x]) / m : 0.0;
  };
  int& count = row_count_[y];
  count = 0;
  Candidate* out = candidates_.get() + static_cast<std::size_t>(y) * kRowCap;
  for (int i = 0; i < n; ++i) {
    if (!(row_edges_[i] & 1)) continue;
    const int xl = row_edges_[i] >> 1;
    int j = i + 1;
    while (j < n && (row_edges_[j] & 1) && (row_edges_[j] >> 1) - xl <= max_row_width) ++j;
    if (j >= n || (row_edges_[j] & 1)) continue;
    const int xr = row_edges_[j] >> 1;
    if (xr - xl > max_row_width) continue;
    const double cs = 0.5 * (cosine(xl) + cosine(xr));
    if (cs < cos_max) continue;
    const double sl = subpixel(xl, 1), sr = subpixel(xr, -1);
    const double width = (sr - sl) * cs;
    if (width < c.min_width_px || width > c.max_width_px) continue;
    // Contrast: the gap's mean bottom-hat level above the level just outside both edges.
    double inside = 0;
    if (xr - xl >= 2) {
      int sum = 0;
      for (int x = xl + 1; x < xr; ++x) sum += b[x];
      inside = static_cast<double>(sum) / (xr - xl - 1);
    } else {
      inside = std::max(b[xl], b[xr]);
    }
    const double outside = 0.5 * (b[std::max(0, xl - 1)] + b[std::min(w - 1, xr + 1)]);
    const double contrast = inside - outside;
    if (contrast < c.min_contrast) continue;
    if (stats) ++stats->candidates;
    const Candidate cand{static_cast<float>(sl), static_cast<float>(sr), static_cast<float>(contrast),
                         static_cast<float>(width), -1};
    if (count < kRowCap) {
      out[count++] = cand;
      continue;
    }
    // A full row keeps its strongest pairs.
    if (stats) ++stats->row_overflow;
    int weakest = 0;
    for (int k = 1; k < count; ++k)
      if (out[k].contrast < out[weakest].contrast) weakest = k;
    if (cand.contrast > out[weakest].contrast) {
      for (int k = weakest; k + 1 < count; ++k) out[k] = out[k + 1];  // keeps the row order
      out[count - 1] = cand;
    }
  }
  // Overlapping pairs (an edge of the gap paired with texture beyond the other edge): the strongest stays.
  int kept = 0;
  for (int k = 0; k < count; ++k) {
    bool best = true;
    for (int j = 0; j < count && best; ++j)
      if (j != k && out[j].left_x <= out[k].right_x && out[k].left_x <= out[j].right_x &&
          (out[j].contrast > out[k].contrast || (out[j].contrast == out[k].contrast && j < k)))
        best = false;
    if (best) out[kept++] = out[k];
  }
  count = kept;
}

void SeamDetector2D::TraceRow(int y, SeamDetectStats* stats) {
  const SeamFeatureConfig& c = config_;
  // Traces that missed more than max_gap_rows rows end here.
  int kept = 0;
  for (int i = 0; i < active_count_; ++i) {
    const int id = active_[i];
    if (y - traces_[id].last_row <= c.max_gap_rows + 1) next_active_[kept++] = id;
  }
  std::swap(active_, next_active_);
  active_count_ = kept;

  Candidate* cand = candidates_.get() + static_cast<std::size_t>(y) * kRowCap;
  const int n = row_count_[y];
  int owner[kRowCap];
  for (int k = 0; k < n; ++k) owner[k] = -1;
  // Longer traces choose first: a young trace (texture) cannot take the pair an established one continues.
  std::sort(active_.get(), active_.get() + active_count_, [&](int a, int b) {
    return traces_[a].count != traces_[b].count ? traces_[a].count > traces_[b].count : a < b;
  });
  for (int i = 0; i < active_count_; ++i) {
    const Trace& t = traces_[active_[i]];
    const int dy = y - t.last_row;
    const float pred = t.centre + t.slope * dy;
    const float tol = static_cast<float>(c.max_jump_px * (1 + 0.25 * (dy - 1)));
    int best = -1;
    float best_cost = 0;
    for (int k = 0; k < n; ++k) {
      if (owner[k] >= 0) continue;
      const float centre = 0.5f * (cand[k].left_x + cand[k].right_x);
      const float cost = std::abs(centre - pred);
      if (cost > tol || std::abs(cand[k].width - t.width) > std::max(1.5f, 0.4f * t.width)) continue;
      if (best < 0 || cost < best_cost) {
        best = k;
        best_cost = cost;
      }
    }
    if (best >= 0) owner[best] = active_[i];
  }
  for (int k = 0; k < n; ++k) {
    const float centre = 0.5f * (cand[k].left_x + cand[k].right_x);
    if (owner[k] >= 0) {
      Trace& t = traces_[owner[k]];
      const float inst = (centre - t.centre) / static_cast<float>(y - t.last_row);
      t.slope = t.count == 1 ? inst : 0.7f * t.slope + 0.3f * inst;
      t.centre = centre;
      t.width = 0.8f * t.width + 0.2f * cand[k].width;
      t.last_row = y;
      ++t.count;
      cand[k].trace = owner[k];
    } else {
      const int id = trace_count_++;
      traces_[id] = Trace{y, y, 1, centre, 0.0f, cand[k].width};
      cand[k].trace = id;
      active_[active_count_++] = id;
      if (stats) ++stats->traces;
    }
  }
}

Status SeamDetector2D::EmitPiece(const Trace& trace, int id, SeamPieces2D* out, SeamDetectStats* stats) {
  const SeamFeatureConfig& c = config_;
  int n = 0;
  for (int y = trace.first_row; y <= trace.last_row; ++y) {
    const Candidate* cand = candidates_.get() + static_cast<std::size_t>(y) * kRowCap;
    for (int k = 0; k < row_count_[y]; ++k)
      if (cand[k].trace == id) {
        t_[n] = y;
        xl_[n] = cand[k].left_x;
        xr_[n] = cand[k].right_x;
        contrast_[n] = cand[k].contrast;
        ++n;
        break;
      }
  }
  if (n < 3) return Status::Ok();
  SH_TRY(left_.Fit(t_.get(), xl_.get(), nullptr, n, c.smoothing_rows));
  SH_TRY(right_.Fit(t_.get(), xr_.get(), nullptr, n, c.smoothing_rows));
  int inliers = 0;
  for (int i = 0; i < n; ++i) {
    const bool in = std::abs(xl_[i] - left_.fitted(i)) <= c.outlier_px &&
                    std::abs(xr_[i] - right_.fitted(i)) <= c.outlier_px;
    if (in) {
      t_[inliers] = t_[i];
      xl_[inliers] = xl_[i];
      xr_[inliers] = xr_[i];
      contrast_[inliers] = contrast_[i];
      ++inliers;
    }
  }
  if (stats) stats->outliers += n - inliers;
  // Ends: an isolated sample (more than 2 rows before / after the next) is where a trace began on texture.
  int lo = 0, hi = inliers;
  while (hi - lo >= 3 && t_[lo + 1] - t_[lo] > 2) ++lo;
  while (hi - lo >= 3 && t_[hi - 1] - t_[hi - 2] > 2) --hi;
  if (lo > 0 || hi < inliers) {
    for (int i = lo; i < hi; ++i) {
      t_[i - lo] = t_[i];
      xl_[i - lo] = xl_[i];
      xr_[i - lo] = xr_[i];
      contrast_[i - lo] = contrast_[i];
    }
    if (stats) stats->outliers += inliers - (hi - lo);
    inliers = hi - lo;
  }
  const int span = inliers > 0 ? static_cast<int>(t_[inliers - 1] - t_[0]) + 1 : 0;
  if (inliers < std::max(3, c.min_rows / 2) || inliers < c.min_fill * span) {
    if (stats) ++stats->short_traces;
    return Status::Ok();
  }
  if (inliers < n) {
    n = inliers;
    SH_TRY(left_.Fit(t_.get(), xl_.get(), nullptr, n, c.smoothing_rows));
    SH_TRY(right_.Fit(t_.get(), xr_.get(), nullptr, n, c.smoothing_rows));
  }
  const int first = static_cast<int>(t_[0]), last = static_cast<int>(t_[n - 1]);
  SeamSample2D* s = out->Append(first, last - first + 1);
  if (!s) {
    if (stats) ++stats->pieces_dropped;
    return Status::Ok();
  }
  double rss = 0, qsum = 0;
  for (int i = 0; i < n; ++i) {
    const double a = xl_[i] - left_.fitted(i), b = xr_[i] - right_.fitted(i);
    rss += a * a + b * b;
  }
  int m = 0;  // next measured row
  for (int y = first; y <= last; ++y, ++s) {
    double sl, sr;
    const double l = left_.Eval(y, &sl), r = std::max(left_.Eval(y), right_.Eval(y, &sr));
    const double slope = 0.5 * (sl + sr);
    s->y = static_cast<float>(y);
    s->left_x = static_cast<float>(l);
    s->right_x = static_cast<float>(r);
    s->centre_x = static_cast<float>(0.5 * (l + r));
    s->slope = static_cast<float>(slope);
    s->width_px = static_cast<float>((r - l) / std::sqrt(1 + slope * slope));
    s->quality = 0;
    while (m < n && t_[m] < y) ++m;
    if (m < n && t_[m] == y)
      s->quality = static_cast<float>(std::min(1.0, contrast_[m] / (2.0 * c.min_contrast)));
    qsum += s->quality;
  }
  SeamPiece2D& p = out->back();
  p.measured = n;
  p.quality = static_cast<float>(qsum / p.count);
  p.rms_px = static_cast<float>(std::sqrt(rss / (2.0 * n)));
  if (stats) ++stats->pieces;
  return Status::Ok();
}

Status SeamDetector2D::Detect(Gray8 image, SeamPieces2D* out, SeamDetectStats* stats) {
  if (!candidates_) return Status::Error(Code::kFailedPrecondition, "seam: detector not configured");
  if (!out || out->capacity() == 0)
    return Status::Error(Code::kInvalidArgument, "seam: no configured output");
  if (image.empty() || image.width != width_ || image.height != height_)
    return Status::Error(Code::kInvalidArgument, "seam: image %dx%d, configured %dx%d", image.width,
                         image.height, width_, height_);
  out->clear();
  if (stats) *stats = SeamDetectStats{};
  const int w = width_, h = height_;
  MutableGray8 bh{bottom_hat_.data(), w, h, w}, edges{edges_.data(), w, h, w},
      closed{closed_.data(), w, h, w};
  SH_TRY(morphology_.BottomHat(image, config_.bottom_hat, bh));
  SH_ASSIGN_OR_RETURN(const int edge_pixels, canny_.Detect(bh, config_.canny, edges));
  if (stats) stats->edge_pixels = edge_pixels;
  if (config_.edge_closing.width == 1 && config_.edge_closing.height == 1) {
    std::memcpy(closed_.data(), edges_.data(), closed_.size());
  } else {
    SH_TRY(morphology_.Close(edges, config_.edge_closing, closed));
  }
  trace_count_ = 0;
  active_count_ = 0;
  for (int y = 0; y < h; ++y) {
    FindCandidates(y, stats);
    TraceRow(y, stats);
  }
  // Long enough traces, longest first, as far as the output holds them; then written in row order.
  int accepted = 0;
  for (int id = 0; id < trace_count_; ++id) {
    const Trace& t = traces_[id];
    if (t.count >= config_.min_rows && t.count >= config_.min_fill * (t.last_row - t.first_row + 1)) {
      order_[accepted++] = id;
    } else if (stats && traces_[id].count >= 3) {
      ++stats->short_traces;
    }
  }
  std::sort(order_.get(), order_.get() + accepted, [&](int a, int b) {
    return traces_[a].count != traces_[b].count ? traces_[a].count > traces_[b].count : a < b;
  });
  int chosen = 0, budget = out->capacity();
  for (int i = 0; i < accepted; ++i) {
    const Trace& t = traces_[order_[i]];
    const int rows = t.last_row - t.first_row + 1;
    if (chosen < limits::kMaxSeamPieces && rows <= budget) {
      order_[chosen++] = order_[i];
      budget -= rows;
    } else if (stats) {
      ++stats->pieces_dropped;
    }
  }
  std::sort(order_.get(), order_.get() + chosen, [&](int a, int b) {
    return traces_[a].first_row != traces_[b].first_row ? traces_[a].first_row < traces_[b].first_row : a < b;
  });
  for (int i = 0; i < chosen; ++i) SH_TRY(EmitPiece(traces_[order_[i]], order_[i], out, stats));
  return Status::Ok();
}

}  // namespace seamhead
