// Westwood HVA reader and writer (vxl-format.md §3): frame-major 3x4 matrices, paired by index.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "byte_reader.hpp"
#include "voxnorm/formats.hpp"

namespace voxnorm {

Animation read_hva(std::span<const std::uint8_t> bytes, const std::string& source,
                   std::vector<Warning>* warnings) {
  const detail::ByteReader in(bytes, source);
  in.require(0, 24, "the 24-byte HVA header");
  Animation a;
  std::memcpy(a.raw_name.data(), in.at(0), 16);
  a.frame_count = in.u32(16);
  const std::uint32_t sections = in.u32(20);
  // F and S are 32-bit, so 48·F·S can pass 2^64: compare in a form that cannot overflow.
  const std::uint64_t names_end = 24 + 16ull * sections;
  const std::uint64_t matrix_bytes = 48ull * a.frame_count;  // per section
  const bool fits = names_end <= bytes.size() &&
                    (sections == 0 || matrix_bytes <= (bytes.size() - names_end) / sections);
  const std::uint64_t expected = fits ? names_end + matrix_bytes * sections : UINT64_MAX;
  if (bytes.size() != expected) {
    in.fail(std::nullopt, {}, std::min<std::uint64_t>(bytes.size(), expected),
            "HVA size mismatch: " + std::to_string(a.frame_count) + " frame(s) x " + std::to_string(sections) +
                " section(s) need " +
                (fits ? std::to_string(expected) : std::string("more than ") + std::to_string(bytes.size())) +
                " bytes, the file has " + std::to_string(bytes.size()));
  }
  if (a.frame_count == 0 && warnings) warnings->push_back({std::nullopt, 16, "the HVA has no frames"});
  a.raw_section_names.resize(sections);
  for (std::uint32_t s = 0; s < sections; ++s) std::memcpy(a.raw_section_names[s].data(), in.at(24 + 16ull * s), 16);
  a.matrices.resize(static_cast<std::size_t>(a.frame_count) * sections);
  const std::uint64_t base = 24 + 16ull * sections;
  bool warned = false;
  for (std::size_t m = 0; m < a.matrices.size(); ++m) {
    for (int k = 0; k < 12; ++k) {
      const float v = in.f32(base + 48 * m + 4 * k);
      a.matrices[m][k] = v;
      if (!std::isfinite(v) && !warned && warnings) {
        warnings->push_back({std::nullopt, base + 48 * m + 4 * k,
                             "matrix of frame " + std::to_string(m / sections) + ", section " +
                                 std::to_string(m % sections) + " has a non-finite value"});
        warned = true;
      }
    }
  }
  return a;
}

std::vector<std::uint8_t> write_hva(const Animation& a) {
  detail::ByteWriter out;
  out.raw(a.raw_name.data(), 16);
  out.u32(a.frame_count);
  out.u32(static_cast<std::uint32_t>(a.section_count()));
  for (const auto& name : a.raw_section_names) out.raw(name.data(), 16);
  for (const auto& m : a.matrices) {
    for (float v : m) out.f32(v);
  }
  return std::move(out.bytes());
}

}  // namespace voxnorm
