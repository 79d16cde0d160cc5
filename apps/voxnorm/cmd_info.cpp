// `voxnorm info FILE... [--json]`: what a model contains, per section.
#include <iomanip>
#include <iostream>

#include "cli_common.hpp"
#include "voxnorm/normal_table.hpp"

namespace voxnorm::cli {
namespace {

struct NormalCounts {
  std::size_t valid = 0, invalid = 0, alias = 0;  // alias: RA2 index 244, read as entry 240
};

NormalCounts count_normals(const Section& s) {
  NormalCounts c;
  const NormalTable* table = NormalTable::for_type(s.normal_type);
  const auto& occupancy = s.grid.occupancy().cells();
  const auto& voxels = s.grid.voxels().cells();
  for (std::size_t i = 0; i < occupancy.size(); ++i) {
    if (!occupancy[i]) continue;
    const std::uint8_t n = voxels[i].normal;
    if (table && table->valid(n)) {
      ++c.valid;
      if (n >= table->size()) ++c.alias;
    } else {
      ++c.invalid;
    }
  }
  return c;
}

const char* table_name(std::uint8_t type) {
  const NormalTable* t = NormalTable::for_type(type);
  return t ? t->name() : "unknown";
}

nlohmann::json section_json(const Section& s, std::size_t index) {
  const NormalCounts c = count_normals(s);
  return {{"index", index},
          {"name", s.name()},
          {"size", {s.grid.nx(), s.grid.ny(), s.grid.nz()}},
          {"voxels", c.valid + c.invalid},
          {"normal_table", table_name(s.normal_type)},
          {"normal_type", s.normal_type},
          {"valid_normals", c.valid},
          {"invalid_normals", c.invalid},
          {"index_244_as_240", c.alias},
          {"scale", s.scale},
          {"min_bounds", s.min_bounds},
          {"max_bounds", s.max_bounds}};
}

nlohmann::json file_json(const ModelFile& f) {
  nlohmann::json j{{"path", f.path.string()}, {"ok", true}};
  std::size_t total = 0;
  nlohmann::json sections = nlohmann::json::array();
  for (std::size_t i = 0; i < f.model.sections.size(); ++i) {
    sections.push_back(section_json(f.model.sections[i], i));
    total += sections.back()["voxels"].get<std::size_t>();
  }
  j["voxels"] = total;
  j["palette_all_zero"] = f.model.palettes.empty() || f.model.palettes[0].all_zero();
  j["sections"] = sections;
  if (f.animation) {
    j["hva"] = {{"path", f.hva_path->string()},
                {"frames", f.animation->frame_count},
                {"sections", f.animation->section_count()},
                {"warnings", warnings_json(f.hva_warnings)}};
  } else {
    j["hva"] = nullptr;
  }
  j["warnings"] = warnings_json(f.warnings);
  return j;
}

void print_text(const ModelFile& f, std::ostream& out) {
  out << f.path.string() << ": " << f.model.sections.size() << " section(s)";
  if (f.animation) {
    out << ", HVA " << f.hva_path->filename().string() << " with " << f.animation->frame_count << " frame(s)";
  } else {
    out << ", no HVA";
  }
  out << "\n";
  for (std::size_t i = 0; i < f.model.sections.size(); ++i) {
    const Section& s = f.model.sections[i];
    const NormalCounts c = count_normals(s);
    out << "  [" << i << "] '" << s.name() << "' " << s.grid.nx() << "x" << s.grid.ny() << "x" << s.grid.nz()
        << ", " << (c.valid + c.invalid) << " voxels, normals " << table_name(s.normal_type) << " ("
        << c.valid << " valid, " << c.invalid << " invalid";
    if (c.alias) out << ", " << c.alias << " use index 244 = 240";
    out << "), scale " << s.scale << ", bounds (" << s.min_bounds[0] << ", " << s.min_bounds[1] << ", "
        << s.min_bounds[2] << ") .. (" << s.max_bounds[0] << ", " << s.max_bounds[1] << ", "
        << s.max_bounds[2] << ")\n";
  }
}

}  // namespace

void add_info(CLI::App& app, int& exit_code) {
  auto* cmd =
      app.add_subcommand("info", "Describe models: sections, sizes, voxel and normal counts, HVA frames");
  auto inputs = std::make_shared<std::vector<std::string>>();
  auto json = std::make_shared<bool>(false);
  cmd->add_option("FILE", *inputs,
                  "VXL model(s), or folders: every .vxl below them; a sibling .hva is read too")
      ->required();
  cmd->add_flag("--json", *json, "Print one JSON document on stdout");
  cmd->callback([inputs, json, &exit_code] {
    nlohmann::json files = nlohmann::json::array();
    for (const ModelInput& input : expand_model_inputs(*inputs, exit_code)) {
      try {
        const ModelFile f = load_model_file(input.path);
        print_warnings(f);
        if (*json) {
          files.push_back(file_json(f));
        } else {
          print_text(f, std::cout);
        }
      } catch (const Error& e) {
        print_error(e);
        exit_code = combine(exit_code, exit_code_for(e));
        if (*json) files.push_back({{"path", input.path.string()}, {"ok", false}, {"error", e.what()}});
      }
    }
    if (*json) std::cout << nlohmann::json{{"files", files}}.dump(2) << "\n";
  });
}

}  // namespace voxnorm::cli
