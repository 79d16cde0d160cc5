// Loading and saving a .vxl together with its sibling .hva.
#include "voxnorm/model_file.hpp"

#include "voxnorm/files.hpp"
#include "voxnorm/formats.hpp"

namespace voxnorm {

ModelFile load_model_file(const std::filesystem::path& path) {
  ModelFile file;
  file.path = path;
  const std::vector<std::uint8_t> bytes = read_file(path);
  file.model = read_vxl(bytes, path.string(), &file.warnings);
  file.hva_path = find_sibling_hva(path);
  if (file.hva_path) {
    const std::vector<std::uint8_t> hva_bytes = read_file(*file.hva_path);
    file.animation = read_hva(hva_bytes, file.hva_path->string(), &file.hva_warnings);
    if (file.animation->section_count() != file.model.sections.size()) {
      file.hva_warnings.push_back({std::nullopt, 20,
                                   "the HVA has " + std::to_string(file.animation->section_count()) +
                                       " section(s) but the model has " +
                                       std::to_string(file.model.sections.size()) +
                                       " (sections pair by index)"});
    }
  }
  return file;
}

void save_model_file(const ModelFile& file, const std::filesystem::path& output, bool overwrite) {
  AtomicWriteBatch batch;
  batch.stage(output, write_vxl(file.model), overwrite);
  if (file.animation) batch.stage(hva_path_for(output), write_hva(*file.animation), overwrite);
  batch.commit();
}

}  // namespace voxnorm
