// Bounds-checked little-endian reads over a byte span; every failure names the byte offset.
#pragma once

#include <bit>
#include <cstdint>
#include <cstring>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "voxnorm/error.hpp"

namespace voxnorm::detail {

class ByteReader {
 public:
  ByteReader(std::span<const std::uint8_t> bytes, const std::string& source)
      : bytes_(bytes), source_(source) {}

  std::size_t size() const { return bytes_.size(); }
  const std::string& source() const { return source_; }

  // Throws unless [offset, offset + length) lies inside the data.
  void require(std::uint64_t offset, std::uint64_t length, const char* what,
               std::optional<std::size_t> section = std::nullopt,
               const std::string& section_name = {}) const {
    if (offset > bytes_.size() || length > bytes_.size() - offset) {
      fail(section, section_name, offset,
           std::string(what) + " needs " + std::to_string(length) + " bytes but the file ends at byte " +
               std::to_string(bytes_.size()));
    }
  }

  std::uint8_t u8(std::uint64_t offset) const { return bytes_[static_cast<std::size_t>(offset)]; }
  std::uint32_t u32(std::uint64_t offset) const {
    std::uint32_t v;
    std::memcpy(&v, bytes_.data() + offset, 4);
    return le(v);
  }
  std::int32_t i32(std::uint64_t offset) const { return static_cast<std::int32_t>(u32(offset)); }
  float f32(std::uint64_t offset) const {
    const std::uint32_t bits = u32(offset);
    float v;
    std::memcpy(&v, &bits, 4);
    return v;
  }
  template <std::size_t N>
  void copy(std::uint64_t offset, std::uint8_t (&out)[N]) const {
    std::memcpy(out, bytes_.data() + offset, N);
  }
  const std::uint8_t* at(std::uint64_t offset) const { return bytes_.data() + offset; }

  [[noreturn]] void fail(std::optional<std::size_t> section, const std::string& section_name,
                         std::optional<std::uint64_t> offset, const std::string& message) const {
    throw Error(Error::Kind::invalid_input, source_, section, section_name, offset, message);
  }

 private:
  static std::uint32_t le(std::uint32_t v) {
    if constexpr (std::endian::native == std::endian::little) return v;
    return __builtin_bswap32(v);
  }
  std::span<const std::uint8_t> bytes_;
  const std::string& source_;
};

// Little-endian appends for writers.
class ByteWriter {
 public:
  std::vector<std::uint8_t>& bytes() { return bytes_; }
  std::size_t size() const { return bytes_.size(); }
  void u8(std::uint8_t v) { bytes_.push_back(v); }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) bytes_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void i32(std::int32_t v) { u32(static_cast<std::uint32_t>(v)); }
  void f32(float v) {
    std::uint32_t bits;
    std::memcpy(&bits, &v, 4);
    u32(bits);
  }
  void raw(const std::uint8_t* data, std::size_t n) { bytes_.insert(bytes_.end(), data, data + n); }
  void put_u32(std::size_t offset, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) bytes_[offset + i] = static_cast<std::uint8_t>(v >> (8 * i));
  }
  void put_i32(std::size_t offset, std::int32_t v) { put_u32(offset, static_cast<std::uint32_t>(v)); }

 private:
  std::vector<std::uint8_t> bytes_;
};

}  // namespace voxnorm::detail
