// Reading and writing Westwood VXL models and HVA animations (see docs/vxl-format notes in
// ../shared/docs/vxl-format.md). Readers are lenient where the game is (warnings) and strict where
// data would be lost or memory read out of bounds (voxnorm::Error with file, section and offset).
//
// Writers emit the canonical encoding used by Westwood-era tools: maximal runs, a trailing
// (skip, 0, 0) record only when the top of a column is empty, dup = count, inclusive span_end,
// lists packed back to back, sections in order. Every real file we have is already canonical, so a
// file read and written back unchanged is byte-identical.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "voxnorm/error.hpp"
#include "voxnorm/model.hpp"

namespace voxnorm {

// `source` names the input in error messages (usually its path).
Model read_vxl(std::span<const std::uint8_t> bytes, const std::string& source,
               std::vector<Warning>* warnings = nullptr);
std::vector<std::uint8_t> write_vxl(const Model& model);

Animation read_hva(std::span<const std::uint8_t> bytes, const std::string& source,
                   std::vector<Warning>* warnings = nullptr);
std::vector<std::uint8_t> write_hva(const Animation& animation);

// Size limits from the format: section sizes are bytes (1..255), VNG caps sections at 512.
inline constexpr std::uint32_t max_sections = 512;

}  // namespace voxnorm
