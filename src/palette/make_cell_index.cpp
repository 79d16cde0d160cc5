// Build-time generator: writes the cube-map cell indices of the TS and RA2 normal tables
// (cell_index.hpp) as constant arrays, for normal_table.cpp to include.
// Usage: make_cell_index OUTPUT [--stats]
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include "palette/cell_index.hpp"
#include "palette/normal_entries.hpp"

namespace {

template <typename T>
void write_array(std::ostream& out, const char* type, const std::string& name, const std::vector<T>& values) {
  out << "inline constexpr " << type << ' ' << name << "[" << values.size() << "] = {";
  for (std::size_t i = 0; i < values.size(); ++i) out << (i % 24 ? " " : "\n    ") << +values[i] << ',';
  out << "\n};\n";
}

}  // namespace

int main(int argc, char** argv) {
  using namespace voxnorm::detail;
  if (argc < 2) {
    std::cerr << "usage: make_cell_index OUTPUT [--stats]\n";
    return 1;
  }
  const std::filesystem::path output = argv[1];
  const std::filesystem::path temporary = output.string() + ".tmp";
  {
    std::ofstream out(temporary);
    out << "// Generated at build time by src/palette/make_cell_index.cpp (see cell_index.hpp); do not "
           "edit.\n"
           "#pragma once\n#include <cstdint>\nnamespace voxnorm::detail {\n"
        << "inline constexpr int generated_cell_index_n = " << cell_index_n << ";\n";
    for (const auto& [name, table] : {std::pair{"ts", std::span<const voxnorm::Vec3>(ts_entries)},
                                      std::pair{"ra2", std::span<const voxnorm::Vec3>(ra2_entries)}}) {
      const CellIndex index = build_cell_index(table, cell_index_n);
      write_array(out, "std::uint16_t", std::string(name) + "_cell_start", index.start);
      write_array(out, "std::uint8_t", std::string(name) + "_cell_entries", index.entries);
      if (argc > 2 && std::string(argv[2]) == "--stats")
        std::cerr << name << ": " << index.entries.size() << " entries in " << index.start.size() - 1
                  << " cells (" << double(index.entries.size()) / double(index.start.size() - 1)
                  << " a cell)\n";
    }
    out << "}  // namespace voxnorm::detail\n";
    if (!out.flush()) {
      std::cerr << "make_cell_index: cannot write " << temporary << '\n';
      return 1;
    }
  }
  std::error_code error;
  std::filesystem::rename(temporary, output, error);
  if (error) {
    std::cerr << "make_cell_index: cannot rename " << temporary << " to " << output << ": " << error.message()
              << '\n';
    return 1;
  }
  return 0;
}
