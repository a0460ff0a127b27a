// Non-owning image views and an owning buffer that is allocated once.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

namespace seamhead {

// A 2-D view: `stride` is in elements, rows are contiguous.
template <typename T>
struct ImageView {
  T* data = nullptr;
  int width = 0;
  int height = 0;
  int stride = 0;

  T* row(int y) const { return data + static_cast<std::ptrdiff_t>(y) * stride; }
  T& at(int x, int y) const { return row(y)[x]; }
  bool empty() const { return data == nullptr || width <= 0 || height <= 0; }
  std::size_t size() const { return static_cast<std::size_t>(width) * height; }
  operator ImageView<const T>() const { return {data, width, height, stride}; }  // NOLINT
};

// Owns width*height elements. Allocate() is for configure time only; the
// scan path only takes views.
template <typename T>
class Image {
 public:
  Image() = default;
  void Allocate(int width, int height) {
    if (width == width_ && height == height_ && data_) return;
    data_ = std::make_unique<T[]>(static_cast<std::size_t>(width) * height);
    width_ = width;
    height_ = height;
  }
  void Fill(T value) {
    for (std::size_t i = 0, n = size(); i < n; ++i) data_[i] = value;
  }
  ImageView<T> view() { return {data_.get(), width_, height_, width_}; }
  ImageView<const T> view() const { return {data_.get(), width_, height_, width_}; }
  T* data() { return data_.get(); }
  const T* data() const { return data_.get(); }
  int width() const { return width_; }
  int height() const { return height_; }
  std::size_t size() const { return static_cast<std::size_t>(width_) * height_; }

 private:
  std::unique_ptr<T[]> data_;
  int width_ = 0;
  int height_ = 0;
};

using Gray8 = ImageView<const std::uint8_t>;
using MutableGray8 = ImageView<std::uint8_t>;

}  // namespace seamhead
