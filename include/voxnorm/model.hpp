// The in-memory model of a Westwood voxel file: sections of voxel grids plus every byte of
// metadata the file carries, so that writing it back changes nothing that was not edited.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace voxnorm {

// A dense 3D grid, x fastest: index = x + nx * (y + ny * z). The one grid layout of the library.
template <typename T>
class Grid3 {
 public:
  Grid3() = default;
  Grid3(int nx, int ny, int nz, T fill = T{})
      : nx_(nx), ny_(ny), nz_(nz), cells_(static_cast<std::size_t>(nx) * ny * nz, fill) {}

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  int nz() const { return nz_; }
  std::size_t size() const { return cells_.size(); }
  bool contains(int x, int y, int z) const {
    return x >= 0 && y >= 0 && z >= 0 && x < nx_ && y < ny_ && z < nz_;
  }
  std::size_t index(int x, int y, int z) const {
    return static_cast<std::size_t>(x) + static_cast<std::size_t>(nx_) * (static_cast<std::size_t>(y) + static_cast<std::size_t>(ny_) * z);
  }
  T& operator()(int x, int y, int z) { return cells_[index(x, y, z)]; }
  const T& operator()(int x, int y, int z) const { return cells_[index(x, y, z)]; }
  T* data() { return cells_.data(); }
  const T* data() const { return cells_.data(); }
  std::vector<T>& cells() { return cells_; }
  const std::vector<T>& cells() const { return cells_; }

 private:
  int nx_ = 0, ny_ = 0, nz_ = 0;
  std::vector<T> cells_;
};

// One voxel of a section: colour is a palette index, normal an index into the section's table.
struct Voxel {
  std::uint8_t colour = 0;
  std::uint8_t normal = 0;
  bool operator==(const Voxel&) const = default;
};

// Occupancy, colour and normal index per cell of a section (x, y, z as in the file: z along spans).
class VoxelGrid {
 public:
  VoxelGrid() = default;
  VoxelGrid(int nx, int ny, int nz) : solid_(nx, ny, nz, 0), voxels_(nx, ny, nz) {}

  int nx() const { return solid_.nx(); }
  int ny() const { return solid_.ny(); }
  int nz() const { return solid_.nz(); }
  bool contains(int x, int y, int z) const { return solid_.contains(x, y, z); }
  bool solid(int x, int y, int z) const { return solid_(x, y, z) != 0; }
  const Voxel& at(int x, int y, int z) const { return voxels_(x, y, z); }
  Voxel& at(int x, int y, int z) { return voxels_(x, y, z); }
  void set(int x, int y, int z, Voxel v) { solid_(x, y, z) = 1; voxels_(x, y, z) = v; }
  void clear(int x, int y, int z) { solid_(x, y, z) = 0; voxels_(x, y, z) = Voxel{}; }
  std::size_t voxel_count() const;
  const Grid3<std::uint8_t>& occupancy() const { return solid_; }
  const Grid3<Voxel>& voxels() const { return voxels_; }
  Grid3<Voxel>& voxels() { return voxels_; }

 private:
  Grid3<std::uint8_t> solid_;  // 1 = solid voxel, 0 = empty
  Grid3<Voxel> voxels_;
};

// The tailer's normal table byte (vxl-format.md §2.4).
enum class NormalTableType : std::uint8_t { tiberian_sun = 2, red_alert_2 = 4 };

// One section (limb): header fields, tailer fields and its voxels. Field bytes are kept raw.
struct Section {
  std::array<std::uint8_t, 16> raw_name{};  // as stored; name() cuts at the first NUL
  std::uint32_t number = 0;                 // header: usually the section index
  std::uint32_t unknown1 = 1;               // header: 1 in practice
  std::uint32_t unknown2 = 0;               // header: 0 or 2
  float scale = 1.0f / 12.0f;               // tailer: scales HVA translations only
  std::array<float, 12> transform{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0};  // row-major 3x4 [R | t]
  std::array<float, 3> min_bounds{};
  std::array<float, 3> max_bounds{};
  std::uint8_t normal_type = 4;  // raw tailer byte 91: 2 = TS, 4 = RA2, anything else kept as is
  VoxelGrid grid;

  std::string name() const;
  void set_name(const std::string& name);  // zero-padded, cut to 15 characters
};

// The palette block of the header (remap bytes + 256 RGB triples, 8-bit when present).
struct PaletteBlock {
  std::uint8_t remap_start = 0x10;
  std::uint8_t remap_end = 0x1F;
  std::array<std::uint8_t, 768> rgb{};
  bool all_zero() const;
};

struct Model {
  std::vector<PaletteBlock> palettes{PaletteBlock{}};  // palette_count blocks (always 1 in practice)
  std::vector<Section> sections;
  std::vector<std::uint8_t> trailing_bytes;  // anything after the tailers, kept for writing back
};

// An HVA animation: frames × sections of row-major 3x4 matrices, paired with VXL sections by index.
struct Animation {
  std::array<std::uint8_t, 16> raw_name{};
  std::vector<std::array<std::uint8_t, 16>> raw_section_names;
  std::uint32_t frame_count = 0;
  std::vector<std::array<float, 12>> matrices;  // frame-major: matrix(f, s) = matrices[f * sections + s]

  std::size_t section_count() const { return raw_section_names.size(); }
  const std::array<float, 12>& matrix(std::size_t frame, std::size_t section) const {
    return matrices[frame * section_count() + section];
  }
};

}  // namespace voxnorm
