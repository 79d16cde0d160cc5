// Shared CLI helpers: messages on stderr, exit codes from error kinds.
#include "cli_common.hpp"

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
