// What the subcommands share: exit codes, message output and the JSON shape of a model.
#pragma once

#include <CLI/CLI.hpp>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "voxnorm/error.hpp"
#include "voxnorm/model_file.hpp"

namespace voxnorm::cli {

// Documented in --help and README.
enum ExitCode : int { exit_ok = 0, exit_usage = 1, exit_bad_input = 2, exit_write_failed = 3 };

// Human messages and warnings go to stderr; stdout carries results only.
void print_warnings(const ModelFile& file);
void print_error(const Error& error);
int exit_code_for(const Error& error);

// Where an error of one input leaves a run of several: the worst code wins (3 over 2).
inline int combine(int so_far, int code) { return so_far > code ? so_far : code; }

nlohmann::json warnings_json(const std::vector<Warning>& warnings);

// A model named on the command line, or found in a folder named there.
struct ModelInput {
  std::filesystem::path path;
  // Where it goes below an output folder: its path below the folder it was found in, or (for a
  // file named itself) its file name.
  std::filesystem::path relative;
};
// Files as given (the reader reports what is wrong with them); a folder stands for every .vxl
// below it (any letter case, subfolders included, in path order). A folder that cannot be
// listed or holds no .vxl is reported (print_error) and adds 2 to the worst exit code so far.
// Models found below `skip` (an output folder inside an input folder) are left out.
std::vector<ModelInput> expand_model_inputs(const std::vector<std::string>& inputs, int& exit_code,
                                            const std::filesystem::path& skip = {});

// Each registers its subcommand; running it (after a successful parse) stores its exit code.
void add_info(CLI::App& app, int& exit_code);
void add_convert(CLI::App& app, int& exit_code);
void add_normals(CLI::App& app, int& exit_code);
void add_eval(CLI::App& app, int& exit_code);
void add_compare(CLI::App& app, int& exit_code);
void add_render(CLI::App& app, int& exit_code);

}  // namespace voxnorm::cli
