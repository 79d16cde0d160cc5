// `voxnorm normals INPUT... (-o OUTPUT | --out-dir DIR | --in-place) [options]`: recompute the
// normals of models and write them with nothing but normal bytes (and, with --game, the table
// type) changed. An INPUT folder stands for every .vxl below it (a whole mod folder).
#include <chrono>
#include <iostream>
#include <set>

#include "cli_common.hpp"
#include "voxnorm/files.hpp"
#include "voxnorm/normals.hpp"

namespace voxnorm::cli {
namespace {

struct NormalsArgs {
  std::vector<std::string> inputs;
  std::string output, out_dir;
  bool in_place = false, only_missing = false, force = false, json = false;
  std::string method = "default", game = "auto", shell = "26", summation = "auto";
  double range = 3.54;
  unsigned threads = 0;
};

const NormalTable& table_for(const std::string& game, const Section& s, const ModelFile& f,
                             std::size_t index) {
  if (game == "ts") return NormalTable::tiberian_sun();
  if (game == "ra2") return NormalTable::red_alert_2();
  const NormalTable* t = NormalTable::for_type(s.normal_type);
  if (!t) {
    throw Error(Error::Kind::invalid_input, f.path.string(), index, s.name(), std::nullopt,
                "unknown normal table type " + std::to_string(s.normal_type) +
                    "; choose one with --game ts or --game ra2");
  }
  return *t;
}

int run(const NormalsArgs& a) {
  const int destinations = !a.output.empty() + !a.out_dir.empty() + a.in_place;
  if (destinations != 1) {
    std::cerr << "voxnorm: error: normals needs exactly one of -o OUTPUT, --out-dir DIR, --in-place\n";
    return exit_usage;
  }
  std::error_code dir_ec;
  if (!a.output.empty() && (a.inputs.size() != 1 || std::filesystem::is_directory(a.inputs[0], dir_ec))) {
    std::cerr << "voxnorm: error: -o takes one input file; use --out-dir DIR for several or for a folder\n";
    return exit_usage;
  }
  NormalOptions options;
  options.method = *parse_normal_method(a.method);
  options.radius = a.range;
  options.threads = a.threads;
  options.shell = a.shell == "6" ? ShellPolicy::face : ShellPolicy::shell26;
  const std::pair<const char*, Summation> summations[] = {{"auto", Summation::automatic},
                                                          {"direct", Summation::direct},
                                                          {"rows", Summation::rows},
                                                          {"grid", Summation::grid},
                                                          {"fft", Summation::fft}};
  for (const auto& [name, value] : summations)
    if (a.summation == name) options.summation = value;
  if (!summation_available(options.summation)) {
    std::cerr << "voxnorm: error: --summation " << a.summation
              << ": this build has no FFTW (VOXNORM_WITH_FFTW)\n";
    return exit_usage;
  }

  int exit_code = exit_ok;
  const std::vector<ModelInput> inputs = expand_model_inputs(a.inputs, exit_code, a.out_dir);
  std::vector<std::filesystem::path> outputs;
  std::set<std::filesystem::path> seen;
  for (const ModelInput& input : inputs) {
    // A folder's models keep their place below it in the output folder.
    std::filesystem::path out = a.in_place          ? input.path
                                : !a.output.empty() ? std::filesystem::path(a.output)
                                                    : std::filesystem::path(a.out_dir) / input.relative;
    if (!seen.insert(std::filesystem::absolute(out).lexically_normal()).second) {
      std::cerr << "voxnorm: error: two inputs would be written to " << out.string() << "\n";
      return exit_usage;
    }
    outputs.push_back(out);
  }
  if (!a.out_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(a.out_dir, ec);
    if (ec) {
      std::cerr << "voxnorm: error: " << a.out_dir << ": cannot create the folder: " << ec.message() << "\n";
      return exit_write_failed;
    }
  }

  nlohmann::json files = nlohmann::json::array();
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    const auto started = std::chrono::steady_clock::now();
    try {
      if (!a.out_dir.empty() && outputs[i].has_parent_path()) {  // a subfolder of a folder input
        std::error_code ec;
        std::filesystem::create_directories(outputs[i].parent_path(), ec);
        if (ec)
          throw Error(Error::Kind::io_write, outputs[i].parent_path().string(), std::nullopt, {},
                      std::nullopt, "cannot create the folder: " + ec.message());
      }
      ModelFile f = load_model_file(inputs[i].path);
      print_warnings(f);
      if (!a.in_place) {
        std::error_code ec;
        if (std::filesystem::equivalent(f.path, outputs[i], ec) ||
            (f.hva_path && std::filesystem::equivalent(*f.hva_path, hva_path_for(outputs[i]), ec))) {
          throw Error(Error::Kind::io_write, outputs[i].string(), std::nullopt, {}, std::nullopt,
                      "is the input (or its .hva); use --in-place to rewrite inputs");
        }
      }
      SectionNormalStats total;
      nlohmann::json sections = nlohmann::json::array();
      for (std::size_t s = 0; s < f.model.sections.size(); ++s) {
        Section& section = f.model.sections[s];
        const NormalTable& table = table_for(a.game, section, f, s);
        const SectionNormalStats st = recompute_section_normals(section, table, options, a.only_missing);
        total.voxels += st.voxels;
        total.surface_voxels += st.surface_voxels;
        total.recomputed += st.recomputed;
        total.changed += st.changed;
        sections.push_back({{"name", section.name()},
                            {"voxels", st.voxels},
                            {"surface_voxels", st.surface_voxels},
                            {"recomputed", st.recomputed},
                            {"normals_changed", st.changed},
                            {"normal_table", table.name()}});
      }
      if (a.in_place) {
        ModelFile vxl_only = std::move(f);
        vxl_only.animation.reset();  // the .hva is not touched in place
        save_model_file(vxl_only, outputs[i], true);
      } else {
        save_model_file(f, outputs[i], a.force);
      }
      const double ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
      if (a.json) {
        files.push_back({{"path", inputs[i].path.string()},
                         {"output", outputs[i].string()},
                         {"ok", true},
                         {"voxels", total.voxels},
                         {"surface_voxels", total.surface_voxels},
                         {"recomputed", total.recomputed},
                         {"normals_changed", total.changed},
                         {"milliseconds", ms},
                         {"sections", sections}});
      }
    } catch (const Error& e) {
      print_error(e);
      exit_code = combine(exit_code, exit_code_for(e));
      if (a.json) files.push_back({{"path", inputs[i].path.string()}, {"ok", false}, {"error", e.what()}});
    }
  }
  if (a.json) {
    std::cout << nlohmann::json{{"method", a.method}, {"range", a.range}, {"files", files}}.dump(2) << "\n";
  }
  return exit_code;
}

}  // namespace

void add_normals(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand("normals", "Recompute the normals of models (only normal bytes change)");
  auto a = std::make_shared<NormalsArgs>();
  std::vector<std::string> method_names;
  for (NormalMethod m : all_normal_methods()) method_names.push_back(normal_method_name(m));
  cmd->add_option("INPUT", a->inputs,
                  "VXL model(s), or folders: every .vxl below them (with --out-dir, in the same subfolders); "
                  "each sibling .hva is copied to the output")
      ->required();
  cmd->add_option("-o,--output", a->output, "Output file (one input only)");
  cmd->add_option("--out-dir", a->out_dir, "Folder for the outputs (created if missing), same file names");
  cmd->add_flag("--in-place", a->in_place, "Rewrite the inputs themselves (the .hva is left as it is)");
  cmd->add_option("--method", a->method, "Estimator")
      ->check(CLI::IsMember(method_names))
      ->capture_default_str();
  cmd->add_option("--range,--radius", a->range, "Neighbourhood radius in voxels (TS preset 1.7)")
      ->check(CLI::Range(1.0, 128.0))
      ->capture_default_str();
  cmd->add_option("--game", a->game, "Normal table: auto keeps each section's own; ts or ra2 sets it")
      ->check(CLI::IsMember({"auto", "ts", "ra2"}))
      ->capture_default_str();
  cmd->add_option(
         "--shell", a->shell,
         "Voxels that receive normals: 26 = any of 26 neighbours outside (default), 6 = a face outside")
      ->check(CLI::IsMember({"6", "26"}))
      ->capture_default_str();
  cmd->add_option(
         "--summation", a->summation,
         "How sums are computed (same normals, different cost): auto picks the cheapest; direct per "
         "voxel; rows (default method), grid (default and gaussian); fft (all but default and neighbors; "
         "builds with FFTW)")
      ->check(CLI::IsMember({"auto", "direct", "rows", "grid", "fft"}))
      ->capture_default_str();
  cmd->add_flag("--only-missing", a->only_missing,
                "Recompute only voxels whose normal index is 0 or invalid");
  cmd->add_option("--threads", a->threads, "Worker threads (0 = all cores); the result does not depend on it")
      ->check(CLI::Range(0u, 1024u))
      ->capture_default_str();
  cmd->add_flag("--force", a->force, "Overwrite existing outputs");
  cmd->add_flag("--json", a->json, "Print per-file statistics as one JSON document");
  cmd->callback([a, &exit_code] { exit_code = run(*a); });
}

}  // namespace voxnorm::cli
