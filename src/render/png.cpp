// PNG encoding and decoding of render images through libpng's simplified API (no setjmp, so no
// longjmp across C++ frames).
#include <png.h>

#include <cstring>

#include "voxnorm/error.hpp"
#include "voxnorm/render.hpp"

namespace voxnorm {

std::vector<std::uint8_t> encode_png(const Image& image) {
  png_image png;
  std::memset(&png, 0, sizeof png);
  png.version = PNG_IMAGE_VERSION;
  png.width = static_cast<png_uint_32>(image.width);
  png.height = static_cast<png_uint_32>(image.height);
  png.format = PNG_FORMAT_RGBA;
  png_alloc_size_t size = 0;
  const png_int_32 stride = image.width * 4;
  if (image.width <= 0 || image.height <= 0 ||
      !png_image_write_get_memory_size(png, size, 0, image.rgba.data(), stride, nullptr)) {
    const std::string why = png.message[0] ? png.message : "empty image";
    png_image_free(&png);
    throw Error(Error::Kind::io_write, {}, std::nullopt, {}, std::nullopt, "cannot encode the PNG: " + why);
  }
  std::vector<std::uint8_t> bytes(size);
  if (!png_image_write_to_memory(&png, bytes.data(), &size, 0, image.rgba.data(), stride, nullptr)) {
    const std::string why = png.message;
    png_image_free(&png);
    throw Error(Error::Kind::io_write, {}, std::nullopt, {}, std::nullopt, "cannot encode the PNG: " + why);
  }
  bytes.resize(size);
  return bytes;
}

Image decode_png(std::span<const std::uint8_t> bytes, const std::string& source) {
  png_image png;
  std::memset(&png, 0, sizeof png);
  png.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&png, bytes.data(), bytes.size())) {
    const std::string why = png.message;
    png_image_free(&png);
    throw Error(Error::Kind::invalid_input, source, std::nullopt, {}, std::nullopt,
                "not a readable PNG: " + why);
  }
  png.format = PNG_FORMAT_RGBA;
  if (png.width > 16384 || png.height > 16384) {
    png_image_free(&png);
    throw Error(Error::Kind::invalid_input, source, std::nullopt, {}, std::nullopt, "PNG too large");
  }
  Image image(static_cast<int>(png.width), static_cast<int>(png.height));
  if (!png_image_finish_read(&png, nullptr, image.rgba.data(), image.width * 4, nullptr)) {
    const std::string why = png.message;
    png_image_free(&png);
    throw Error(Error::Kind::invalid_input, source, std::nullopt, {}, std::nullopt,
                "not a readable PNG: " + why);
  }
  return image;
}

}  // namespace voxnorm
