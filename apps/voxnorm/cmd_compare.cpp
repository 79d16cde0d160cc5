// `voxnorm compare A B [--json]`: how far apart the normals of two models with the same geometry
// are, per section (what recomputing did to a model's existing normals).
#include <cstdio>
#include <iostream>

#include "cli_common.hpp"
#include "voxnorm/evaluation.hpp"
#include "voxnorm/normal_table.hpp"

namespace voxnorm::cli {
namespace {

struct SectionComparison {
  std::string name;
  ErrorStats angles;
  std::size_t voxels = 0, differing = 0, without_direction = 0;
};

std::vector<SectionComparison> compare_models(const ModelFile& a, const ModelFile& b) {
  if (a.model.sections.size() != b.model.sections.size()) {
    throw Error(Error::Kind::invalid_input, b.path.string(), std::nullopt, {}, std::nullopt,
                "has " + std::to_string(b.model.sections.size()) + " section(s), " + a.path.string() + " has " +
                    std::to_string(a.model.sections.size()) + ": not the same model");
  }
  std::vector<SectionComparison> result;
  for (std::size_t s = 0; s < a.model.sections.size(); ++s) {
    const Section &sa = a.model.sections[s], &sb = b.model.sections[s];
    if (sa.grid.nx() != sb.grid.nx() || sa.grid.ny() != sb.grid.ny() || sa.grid.nz() != sb.grid.nz() ||
        sa.grid.occupancy().cells() != sb.grid.occupancy().cells()) {
      throw Error(Error::Kind::invalid_input, b.path.string(), s, sb.name(), std::nullopt,
                  "its voxels differ from section " + std::to_string(s) + " of " + a.path.string() +
                      " (compare needs the same geometry)");
    }
    const NormalTable* ta = NormalTable::for_type(sa.normal_type);
    const NormalTable* tb = NormalTable::for_type(sb.normal_type);
    SectionComparison c;
    c.name = sa.name();
    std::vector<double> angles;
    const auto& occupied = sa.grid.occupancy().cells();
    for (std::size_t i = 0; i < occupied.size(); ++i) {
      if (!occupied[i]) continue;
      ++c.voxels;
      const std::uint8_t na = sa.grid.voxels().cells()[i].normal, nb = sb.grid.voxels().cells()[i].normal;
      const auto da = ta ? ta->direction(na) : std::nullopt;
      const auto db = tb ? tb->direction(nb) : std::nullopt;
      if (!da || !db) {
        ++c.without_direction;
        continue;
      }
      const bool same = ta == tb && na == nb;
      const double angle = same ? 0.0 : angle_degrees(*da, *db);
      c.differing += !same;
      angles.push_back(angle);
    }
    c.angles = error_stats(std::move(angles));
    result.push_back(std::move(c));
  }
  return result;
}

}  // namespace

void add_compare(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand("compare", "Angles between the normals of two models with the same geometry");
  auto first = std::make_shared<std::string>(), second = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  cmd->add_option("A", *first, "First model")->required();
  cmd->add_option("B", *second, "Second model (same sections and voxels)")->required();
  cmd->add_flag("--json", *json, "One JSON document");
  cmd->callback([first, second, json, &exit_code] {
    try {
      const ModelFile a = load_model_file(*first), b = load_model_file(*second);
      print_warnings(a);
      print_warnings(b);
      const auto sections = compare_models(a, b);
      if (*json) {
        nlohmann::json list = nlohmann::json::array();
        for (const auto& c : sections)
          list.push_back({{"name", c.name}, {"voxels", c.voxels}, {"differing", c.differing},
                          {"without_direction", c.without_direction}, {"mean", c.angles.mean},
                          {"median", c.angles.median}, {"p95", c.angles.p95}, {"max", c.angles.max}});
        std::cout << nlohmann::json{{"a", *first}, {"b", *second}, {"sections", list}}.dump(2) << "\n";
      } else {
        std::printf("%-4s %-16s %8s %9s %7s %7s %7s %7s %10s\n", "#", "section", "voxels", "differ", "mean", "median",
                    "p95", "max", "no normal");
        for (std::size_t i = 0; i < sections.size(); ++i) {
          const auto& c = sections[i];
          std::printf("%-4zu %-16s %8zu %9zu %7.2f %7.2f %7.2f %7.2f %10zu\n", i, c.name.c_str(), c.voxels, c.differing,
                      c.angles.mean, c.angles.median, c.angles.p95, c.angles.max, c.without_direction);
        }
      }
    } catch (const Error& e) {
      print_error(e);
      exit_code = combine(exit_code, exit_code_for(e));
    }
  });
}

}  // namespace voxnorm::cli
