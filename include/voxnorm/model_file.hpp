// A model as it lives on disk: the .vxl, its sibling .hva (when there is one) and what reading
// them reported. Loading and saving here is what the CLI commands share.
#pragma once

#include <filesystem>
#include <optional>
#include <vector>

#include "voxnorm/error.hpp"
#include "voxnorm/model.hpp"

namespace voxnorm {

struct ModelFile {
  std::filesystem::path path;
  Model model;
  std::optional<std::filesystem::path> hva_path;
  std::optional<Animation> animation;
  std::vector<Warning> warnings;      // from the .vxl
  std::vector<Warning> hva_warnings;  // from the .hva
};

// Reads `path` and its sibling .hva. Throws Error naming the file that failed.
ModelFile load_model_file(const std::filesystem::path& path);

// Writes the model to `output` and, when it has an animation, the .hva beside it
// (hva_path_for(output)); both are staged first and renamed together, so either both land or
// neither does. Throws Error(io_write) when a destination exists and !overwrite.
void save_model_file(const ModelFile& file, const std::filesystem::path& output, bool overwrite);

}  // namespace voxnorm
