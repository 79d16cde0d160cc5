// voxnorm: surface normals for Westwood voxel models. This file only wires the subcommands.
#include "cli_common.hpp"
#include "process_heap.hpp"

int main(int argc, char** argv) {
  using namespace voxnorm::cli;
  prepare_process_heap();  // before anything allocates much (process_heap.hpp)
  CLI::App app{"voxnorm: read, check and recompute the normals of Westwood VXL/HVA voxel models"};
  app.footer(
      "Exit codes: 0 success, 1 bad usage, 2 unreadable or invalid input, 3 output could not be "
      "written.\nWith several inputs each is processed; the exit code is the worst outcome.");
  app.require_subcommand(1, 1);
  app.set_version_flag("--version", "voxnorm 0.1.0");
  int exit_code = exit_ok;
  add_info(app, exit_code);
  add_convert(app, exit_code);
  add_normals(app, exit_code);
  add_eval(app, exit_code);
  add_compare(app, exit_code);
  add_render(app, exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? exit_ok : exit_usage;
  }
  return exit_code;
}
