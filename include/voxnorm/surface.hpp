// Which voxels are on the surface (paper §2.2): the outside is flood-filled from a corner of a
// padded grid; empty cells it does not reach are enclosed cavities and count as interior.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "voxnorm/model.hpp"

namespace voxnorm {

// Which solid voxels receive a normal.
enum class ShellPolicy {
  face,  // voxels with an outside cell among their 6 face neighbours
  // voxels with an outside cell among their 26 neighbours: also the second layer seen through
  // diagonal gaps, which shows as "black dots" in game when left without normals (the default)
  shell26,
};

class Surface {
 public:
  enum Label : std::uint8_t { outside = 0, solid = 1, cavity = 2, shell_flag = 4 };

  // `threads`: 0 = all cores; the result does not depend on it.
  Surface(const VoxelGrid& grid, ShellPolicy policy, unsigned threads = 0);

  int nx() const { return nx_; }
  int ny() const { return ny_; }
  int nz() const { return nz_; }
  // Solid or enclosed cavity; false outside the section's grid.
  bool inside(int x, int y, int z) const { return (label(x, y, z) & 3) != outside; }
  bool outside_cell(int x, int y, int z) const { return (label(x, y, z) & 3) == outside; }
  bool in_shell(int x, int y, int z) const { return (label(x, y, z) & shell_flag) != 0; }
  std::uint8_t label(int x, int y, int z) const { return labels_[index(x, y, z)]; }
  // The labels of row (y, z): element x is label(x, y, z), for x from −1 to nx.
  const std::uint8_t* label_row(int y, int z) const { return labels_.get() + index(0, y, z); }
  // The voxels that receive normals, x fastest then y then z.
  const std::vector<std::array<int, 3>>& shell() const { return shell_; }
  std::size_t cavity_cells() const { return cavity_cells_; }

 private:
  // Frees the labels (from the library's working blocks, as its estimators' arrays).
  struct Free {
    std::size_t bytes = 0;
    void operator()(std::uint8_t* p) const noexcept;
  };
  static std::unique_ptr<std::uint8_t[], Free> labels_array(std::size_t cells);
  // Index of section cell (x, y, z) in the padded grid, x fastest; −1 to n are valid.
  std::size_t index(int x, int y, int z) const {
    return static_cast<std::size_t>(x + 1) + row_ * static_cast<std::size_t>(y + 1) +
           slice_ * static_cast<std::size_t>(z + 1);
  }

  int nx_, ny_, nz_;
  std::size_t row_, slice_;  // strides of the padded grid: nx + 2 and (nx + 2)(ny + 2)
  // The section grid with one outside cell of padding on every side.
  std::unique_ptr<std::uint8_t[], Free> labels_;
  std::vector<std::array<int, 3>> shell_;
  std::size_t cavity_cells_ = 0;
};

}  // namespace voxnorm
