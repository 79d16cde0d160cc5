// Palettes for previews: .pal files (6- or 8-bit), the model's own palette, the grey fallback.
#include <algorithm>

#include "voxnorm/error.hpp"
#include "voxnorm/render.hpp"

namespace voxnorm {

Palette grey_ramp_palette() {
  Palette p{};
  for (int i = 0; i < 256; ++i) {
    const auto grey = static_cast<std::uint8_t>(48 + 207 * i / 255);
    p[3 * i] = p[3 * i + 1] = p[3 * i + 2] = grey;
  }
  return p;
}

Palette read_palette(std::span<const std::uint8_t> bytes, const std::string& source) {
  if (bytes.size() != 768) {
    throw Error(
        Error::Kind::invalid_input, source, std::nullopt, {}, std::nullopt,
        "a palette file has 768 bytes (256 RGB triples), this one has " + std::to_string(bytes.size()));
  }
  Palette p{};
  // Westwood .pal files store 6-bit values; a file with any value above 63 is 8-bit already.
  const bool six_bit = std::all_of(bytes.begin(), bytes.end(), [](std::uint8_t b) { return b <= 63; });
  for (std::size_t i = 0; i < p.size(); ++i) {
    p[i] = six_bit ? static_cast<std::uint8_t>((bytes[i] * 255 + 31) / 63) : bytes[i];
  }
  return p;
}

Palette choose_palette(const Model& model, const std::optional<Palette>& external) {
  if (!model.palettes.empty() && !model.palettes[0].all_zero()) return model.palettes[0].rgb;
  if (external) return *external;
  return grey_ramp_palette();
}

}  // namespace voxnorm
