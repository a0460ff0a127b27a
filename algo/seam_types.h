// Fixed-capacity containers of the seam stages: items (2-D matches, 3-D points, curve samples) in pieces.
// Configure() allocates the items once; adding, filtering and clearing never allocate.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <memory>
#include <span>

#include "algo/core/fixed_vector.h"
#include "algo/core/status.h"
#include "config/limits.h"

namespace seamhead {

// A range of items of one piece: [first, first + count).
struct SeamRange {
  int first = 0, count = 0;
  bool closed = false;  // a ring: the last item is followed by the first
};

// Fixed-capacity list of items in pieces (matches or 3-D points).
template <typename T>
class SeamPieceList {
 public:
  Status Configure(int capacity) {
    if (capacity < 1 || capacity > 1 << 24)
      return Status::Error(Code::kInvalidArgument, "seam list: capacity %d", capacity);
    items_ = std::make_unique<T[]>(capacity);
    capacity_ = capacity;
    clear();
    return Status::Ok();
  }
  void clear() {
    pieces_.clear();
    size_ = 0;
  }
  int capacity() const { return capacity_; }
  int size() const { return size_; }
  std::span<const SeamRange> pieces() const { return pieces_; }
  std::span<const T> items(const SeamRange& r) const {
    return {items_.get() + r.first, static_cast<std::size_t>(r.count)};
  }
  std::span<T> items(const SeamRange& r) {
    return {items_.get() + r.first, static_cast<std::size_t>(r.count)};
  }
  std::span<const T> all() const { return {items_.get(), static_cast<std::size_t>(size_)}; }
  // Building: BeginPiece(), Add()..., EndPiece() (an empty piece is dropped).
  bool BeginPiece() {
    if (pieces_.full()) return false;
    open_ = size_;
    return true;
  }
  bool Add(const T& item) {
    if (size_ >= capacity_) return false;
    items_[size_++] = item;
    return true;
  }
  void EndPiece(bool closed = false) {
    if (size_ > open_) (void)pieces_.push_back(SeamRange{open_, size_ - open_, closed});
  }
  // Drops the items added since BeginPiece().
  void DropPiece() { size_ = open_; }
  int open_size() const { return size_ - open_; }
  // A ring cut by a gap at its start: moves the last piece's items in front of the first piece's and
  // makes them one piece (no allocation: a rotation in place).
  void JoinLastToFirst() {
    if (pieces_.size() < 2) return;
    const SeamRange last = pieces_.back();
    std::rotate(items_.get(), items_.get() + last.first, items_.get() + last.first + last.count);
    pieces_.pop_back();
    for (int p = 1; p < pieces_.size(); ++p) pieces_[p].first += last.count;
    pieces_[0].count += last.count;
    pieces_[0].closed = false;
  }
  // Keeps the items for which keep(item) holds, pieces shrink (and vanish when empty).
  template <typename Keep>
  void Filter(Keep keep) {
    int out = 0, np = 0;
    for (int p = 0; p < pieces_.size(); ++p) {
      const SeamRange r = pieces_[p];
      const int start = out;
      for (int i = r.first; i < r.first + r.count; ++i)
        if (keep(items_[i])) items_[out++] = items_[i];
      if (out > start) pieces_[np++] = SeamRange{start, out - start, r.closed && out - start == r.count};
    }
    while (pieces_.size() > np) pieces_.pop_back();
    size_ = out;
  }

 private:
  FixedVector<SeamRange, limits::kMaxSeamPieces> pieces_;
  std::unique_ptr<T[]> items_;
  int capacity_ = 0, size_ = 0, open_ = 0;
};

// A sample of a 3-D curve.
struct CurveSample {
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d tangent = Eigen::Vector3d::UnitX();  // unit, along the piece
};

}  // namespace seamhead
