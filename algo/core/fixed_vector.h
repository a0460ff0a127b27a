// A vector with a fixed capacity N stored inline: never allocates, and
// push_back refuses (returns false) instead of growing when full. For tables
// whose bound is a capacity in config/limits.h (regions, seam points, jobs).
#pragma once

#include <array>
#include <cstddef>
#include <span>

namespace seamhead {

template <typename T, int N>
class FixedVector {
 public:
  static constexpr int kCapacity = N;

  int size() const { return size_; }
  static constexpr int capacity() { return N; }
  bool empty() const { return size_ == 0; }
  bool full() const { return size_ == N; }
  void clear() { size_ = 0; }
  // Appends a copy; false (and nothing changes) when full.
  [[nodiscard]] bool push_back(const T& value) {
    if (size_ == N) return false;
    items_[size_++] = value;
    return true;
  }
  void pop_back() {
    if (size_ > 0) --size_;
  }
  T& operator[](int i) { return items_[i]; }
  const T& operator[](int i) const { return items_[i]; }
  T& back() { return items_[size_ - 1]; }
  T* begin() { return items_.data(); }
  T* end() { return items_.data() + size_; }
  const T* begin() const { return items_.data(); }
  const T* end() const { return items_.data() + size_; }
  T* data() { return items_.data(); }
  const T* data() const { return items_.data(); }
  operator std::span<T>() { return {items_.data(), static_cast<std::size_t>(size_)}; }              // NOLINT
  operator std::span<const T>() const { return {items_.data(), static_cast<std::size_t>(size_)}; }  // NOLINT

 private:
  std::array<T, N> items_{};
  int size_ = 0;
};

}  // namespace seamhead
