// `voxnorm convert INPUT -o OUTPUT [--force]`: read a model (and its .hva) and write it back.
#include <iostream>

#include "cli_common.hpp"
#include "voxnorm/files.hpp"

namespace voxnorm::cli {

void add_convert(CLI::App& app, int& exit_code) {
  auto* cmd = app.add_subcommand("convert", "Read a VXL (and its .hva) and write it back in canonical form");
  auto input = std::make_shared<std::string>();
  auto output = std::make_shared<std::string>();
  auto force = std::make_shared<bool>(false);
  cmd->add_option("INPUT", *input, "VXL model to read")->required();
  cmd->add_option("-o,--output", *output, "VXL file to write (the .hva goes beside it)")->required();
  cmd->add_flag("--force", *force, "Overwrite OUTPUT (and its .hva) if they exist");
  cmd->callback([input, output, force, &exit_code] {
    try {
      const ModelFile f = load_model_file(*input);
      print_warnings(f);
      std::error_code ec;
      const bool same_model = std::filesystem::equivalent(*input, *output, ec);
      const bool same_hva = f.hva_path && std::filesystem::equivalent(*f.hva_path, hva_path_for(*output), ec);
      if (same_model || same_hva) {
        throw Error(Error::Kind::io_write, *output, std::nullopt, {}, std::nullopt,
                    "is the input (or its .hva); convert never rewrites its input, choose another output");
      }
      save_model_file(f, *output, *force);
    } catch (const Error& e) {
      print_error(e);
      exit_code = combine(exit_code, exit_code_for(e));
    }
  });
}

}  // namespace voxnorm::cli
