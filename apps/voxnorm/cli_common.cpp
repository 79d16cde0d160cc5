// Shared CLI helpers: messages on stderr, exit codes from error kinds.
#include "cli_common.hpp"

#include <algorithm>
#include <cctype>
#include <iostream>

namespace voxnorm::cli {

namespace {
void print_warning_list(const std::string& file, const std::vector<Warning>& warnings) {
  for (const Warning& w : warnings) {
    std::cerr << "voxnorm: warning: " << file;
    if (w.section) std::cerr << ": section " << *w.section;
    if (w.offset) std::cerr << ": byte " << *w.offset;
    std::cerr << ": " << w.message << "\n";
  }
}
}  // namespace

void print_warnings(const ModelFile& file) {
  print_warning_list(file.path.string(), file.warnings);
  if (file.hva_path) print_warning_list(file.hva_path->string(), file.hva_warnings);
}

void print_error(const Error& error) { std::cerr << "voxnorm: error: " << error.what() << "\n"; }

int exit_code_for(const Error& error) {
  return error.kind() == Error::Kind::io_write ? exit_write_failed : exit_bad_input;
}

std::vector<ModelInput> expand_model_inputs(const std::vector<std::string>& inputs, int& exit_code,
                                            const std::filesystem::path& skip) {
  namespace fs = std::filesystem;
  std::vector<ModelInput> models;
  const fs::path skipped = skip.empty() ? fs::path() : fs::absolute(skip).lexically_normal();
  auto below_skipped = [&](const fs::path& p) {
    if (skipped.empty()) return false;
    const fs::path rel = fs::absolute(p).lexically_normal().lexically_relative(skipped);
    return !rel.empty() && *rel.begin() != "..";
  };
  for (const std::string& input : inputs) {
    std::error_code ec;
    if (!fs::is_directory(input, ec)) {
      models.push_back({input, fs::path(input).filename()});
      continue;
    }
    std::vector<fs::path> found;
    fs::recursive_directory_iterator it(input, fs::directory_options::skip_permission_denied, ec), end;
    for (; !ec && it != end; it.increment(ec)) {
      std::string ext = it->path().extension().string();
      for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      std::error_code file_ec;
      if (ext == ".vxl" && it->is_regular_file(file_ec) && !below_skipped(it->path()))
        found.push_back(it->path());
    }
    if (ec || found.empty()) {
      print_error(Error(Error::Kind::io_read, input, std::nullopt, {}, std::nullopt,
                        ec ? "cannot list the folder: " + ec.message() : "the folder holds no .vxl file"));
      exit_code = combine(exit_code, exit_bad_input);
      continue;
    }
    std::sort(found.begin(), found.end());
    for (const fs::path& p : found) models.push_back({p, p.lexically_relative(input)});
  }
  return models;
}

nlohmann::json warnings_json(const std::vector<Warning>& warnings) {
  nlohmann::json list = nlohmann::json::array();
  for (const Warning& w : warnings) {
    nlohmann::json j{{"message", w.message}};
    j["section"] = w.section ? nlohmann::json(*w.section) : nlohmann::json(nullptr);
    j["offset"] = w.offset ? nlohmann::json(*w.offset) : nlohmann::json(nullptr);
    list.push_back(j);
  }
  return list;
}

}  // namespace voxnorm::cli
