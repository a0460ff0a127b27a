// JPEG encoding of the page's images (libjpeg-turbo through the libjpeg API). Page threads only:
// allocates. libjpeg's fatal errors return as a Status, never exit().
#pragma once

#include <cstdint>
#include <string>

#include "algo/core/status.h"

namespace seamhead::fw {

// `channels` 1 (gray) or 3 (RGB, interleaved); rows are `width * channels` bytes apart; quality 1..100.
Result<std::string> EncodeJpeg(const std::uint8_t* pixels, int width, int height, int channels, int quality);

}  // namespace seamhead::fw
