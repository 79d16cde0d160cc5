// Helpers shared by the tests: where the shared data is, small synthetic models, running the CLI.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <sys/wait.h>
#include <unistd.h>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "voxnorm/formats.hpp"
#include "voxnorm/model.hpp"
#include "voxnorm/shapes.hpp"

namespace voxnorm::test {

// ../shared/data, or $VOXNORM_SHARED_DATA; empty when it does not exist.
inline std::filesystem::path shared_data() {
  const char* env = std::getenv("VOXNORM_SHARED_DATA");
  std::filesystem::path p = env ? env : VOXNORM_SHARED_DATA_DEFAULT;
  std::error_code ec;
  return std::filesystem::is_directory(p, ec) ? p : std::filesystem::path{};
}

#define VOXNORM_REQUIRE_SHARED(subdir)                                                     \
  const std::filesystem::path shared_dir = ::voxnorm::test::shared_data() / (subdir);       \
  if (::voxnorm::test::shared_data().empty() || !std::filesystem::is_directory(shared_dir)) \
  GTEST_SKIP() << "shared data not found (" << VOXNORM_SHARED_DATA_DEFAULT << "/" << (subdir) << ")"

inline std::vector<std::filesystem::path> shared_models() {
  std::vector<std::filesystem::path> models;
  const auto dir = shared_data() / "vxl";
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".vxl") models.push_back(e.path());
  std::sort(models.begin(), models.end());
  return models;
}

// A small model with a few columns that exercise every encoding case.
inline Model small_model(int nx = 4, int ny = 3, int nz = 6, std::uint8_t normal_type = 4) {
  Model m;
  for (int i = 0; i < 768; ++i) m.palettes[0].rgb[i] = static_cast<std::uint8_t>(i * 7);
  Section s;
  s.set_name("BODY");
  s.normal_type = normal_type;
  s.min_bounds = {-2, -1.5f, 0};
  s.max_bounds = {2, 1.5f, 6};
  s.grid = VoxelGrid(nx, ny, nz);
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x)
      for (int z = 0; z < nz; ++z)
        if ((x + 2 * y + z) % 3 != 0 && !(x == 0 && y == 0))
          s.grid.set(x, y, z, Voxel{static_cast<std::uint8_t>(x * 10 + z), static_cast<std::uint8_t>((y * 7 + z) % 36)});
  m.sections.push_back(s);
  return m;
}

struct CommandResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

inline std::string read_text(const std::filesystem::path& p) {
  std::FILE* f = std::fopen(p.c_str(), "rb");
  if (!f) return {};
  std::string s;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) s.append(buf, n);
  std::fclose(f);
  return s;
}

inline void write_bytes(const std::filesystem::path& p, const std::vector<std::uint8_t>& bytes) {
  std::FILE* f = std::fopen(p.c_str(), "wb");
  ASSERT_NE(f, nullptr) << p;
  std::fwrite(bytes.data(), 1, bytes.size(), f);
  std::fclose(f);
}

inline std::vector<std::uint8_t> read_bytes(const std::filesystem::path& p) {
  const std::string s = read_text(p);
  return {s.begin(), s.end()};
}

// Runs the built voxnorm binary with `args` (already shell-quoted where needed).
inline CommandResult run_cli(const std::string& args, const std::filesystem::path& scratch) {
  const auto out = scratch / "stdout.txt", err = scratch / "stderr.txt";
  const std::string cmd = std::string("'") + VOXNORM_CLI_PATH + "' " + args + " >'" + out.string() + "' 2>'" +
                          err.string() + "' </dev/null";
  const int status = std::system(cmd.c_str());
  CommandResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_text(out);
  r.err = read_text(err);
  return r;
}

// A fresh folder under the test temp dir, removed at the end of the test.
class ScratchDir {
 public:
  ScratchDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("voxnorm-" + std::string(info->test_suite_name()) + "-" + info->name() + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// A path quoted for the shell command lines of run_cli.
inline std::string q(const std::filesystem::path& p) { return "'" + p.string() + "'"; }

// Writes the bundled example (NAME.vxl + NAME.hva) into `dir`; returns the .vxl path.
inline std::filesystem::path write_example(const ScratchDir& dir, const std::string& name = "demo") {
  const ExampleModel ex = make_example_model();
  write_bytes(dir / (name + ".vxl"), write_vxl(ex.model));
  write_bytes(dir / (name + ".hva"), write_hva(ex.animation));
  return dir / (name + ".vxl");
}

}  // namespace voxnorm::test
