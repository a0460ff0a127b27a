#include "firmware/web/jpeg.h"

#include <csetjmp>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include <jpeglib.h>

namespace seamhead::fw {

namespace {
struct ErrorManager {
  jpeg_error_mgr base;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

void OnError(j_common_ptr info) {
  auto* e = reinterpret_cast<ErrorManager*>(info->err);
  (*info->err->format_message)(info, e->message);
  std::longjmp(e->jump, 1);
}

void OnMessage(j_common_ptr) {}  // warnings are not printed to stderr

// Only trivially destructible objects live between setjmp and longjmp here.
bool Compress(const std::uint8_t* pixels, int width, int height, int channels, int quality, unsigned char** out,
              unsigned long* size, char* message) {
  jpeg_compress_struct c;
  ErrorManager err;
  c.err = jpeg_std_error(&err.base);
  err.base.error_exit = OnError;
  err.base.output_message = OnMessage;
  if (setjmp(err.jump)) {
    jpeg_destroy_compress(&c);
    std::memcpy(message, err.message, sizeof err.message);
    return false;
  }
  jpeg_create_compress(&c);
  jpeg_mem_dest(&c, out, size);
  c.image_width = static_cast<JDIMENSION>(width);
  c.image_height = static_cast<JDIMENSION>(height);
  c.input_components = channels;
  c.in_color_space = channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
  jpeg_set_defaults(&c);
  jpeg_set_quality(&c, quality, TRUE);
  c.dct_method = JDCT_IFAST;  // the fast integer DCT: these are live views, not archives
  jpeg_start_compress(&c, TRUE);
  const std::size_t stride = static_cast<std::size_t>(width) * channels;
  while (c.next_scanline < c.image_height) {
    JSAMPROW row = const_cast<JSAMPROW>(pixels + c.next_scanline * stride);
    jpeg_write_scanlines(&c, &row, 1);
  }
  jpeg_finish_compress(&c);
  jpeg_destroy_compress(&c);
  return true;
}
}  // namespace

Result<std::string> EncodeJpeg(const std::uint8_t* pixels, int width, int height, int channels, int quality) {
  if (!pixels || width < 1 || height < 1 || (channels != 1 && channels != 3) || quality < 1 || quality > 100)
    return Status::Error(Code::kInvalidArgument, "jpeg: bad image %dx%dx%d (quality %d)", width, height, channels,
                         quality);
  unsigned char* out = nullptr;
  unsigned long size = 0;
  char message[JMSG_LENGTH_MAX] = {};
  const bool ok = Compress(pixels, width, height, channels, quality, &out, &size, message);
  std::string bytes;
  if (ok && out) bytes.assign(reinterpret_cast<const char*>(out), size);
  std::free(out);
  if (!ok) return Status::Error(Code::kInternal, "jpeg: %s", message);
  return bytes;
}

}  // namespace seamhead::fw
