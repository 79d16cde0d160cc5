// Small helpers of the model types and the library's error message format.
#include <algorithm>
#include <cstring>

#include "voxnorm/error.hpp"
#include "voxnorm/model.hpp"

namespace voxnorm {

std::size_t VoxelGrid::voxel_count() const {
  return static_cast<std::size_t>(std::count(solid_.cells().begin(), solid_.cells().end(), std::uint8_t{1}));
}

std::string Section::name() const {
  const auto end = std::find(raw_name.begin(), raw_name.end(), std::uint8_t{0});
  return std::string(raw_name.begin(), end);
}

void Section::set_name(const std::string& name) {
  raw_name.fill(0);
  std::memcpy(raw_name.data(), name.data(), std::min<std::size_t>(name.size(), 15));
}

bool PaletteBlock::all_zero() const {
  return std::all_of(rgb.begin(), rgb.end(), [](std::uint8_t b) { return b == 0; });
}

namespace {
std::string compose(const std::string& file, std::optional<std::size_t> section, const std::string& section_name,
                    std::optional<std::uint64_t> offset, const std::string& message) {
  std::string text = file.empty() ? std::string("<input>") : file;
  if (section) {
    text += ": section " + std::to_string(*section);
    if (!section_name.empty()) text += " '" + section_name + "'";
  }
  if (offset) text += ": byte " + std::to_string(*offset);
  return text + ": " + message;
}
}  // namespace

Error::Error(Kind kind, std::string file, std::optional<std::size_t> section, std::string section_name,
             std::optional<std::uint64_t> offset, std::string message)
    : std::runtime_error(compose(file, section, section_name, offset, message)),
      kind_(kind),
      file_(std::move(file)),
      section_(section),
      section_name_(std::move(section_name)),
      offset_(offset),
      message_(std::move(message)) {}

}  // namespace voxnorm
