// File I/O with the guarantees the CLI promises: bounded reads, and writes that go to a temporary
// file in the destination folder and are renamed into place, so a failure never leaves a partial
// or damaged file behind.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace voxnorm {

// Reads a whole file; throws Error(io_read) naming the path. Refuses files over `max_bytes`.
std::vector<std::uint8_t> read_file(const std::filesystem::path& path,
                                    std::uint64_t max_bytes = 1ull << 30);

// A set of files written together: each is staged as a temporary file beside its destination,
// and commit() renames them all into place. Destroying an uncommitted batch removes the temporaries.
class AtomicWriteBatch {
 public:
  AtomicWriteBatch() = default;
  AtomicWriteBatch(const AtomicWriteBatch&) = delete;
  AtomicWriteBatch& operator=(const AtomicWriteBatch&) = delete;
  ~AtomicWriteBatch();

  // Throws Error(io_write) when the destination exists and !overwrite, or the temporary fails.
  void stage(const std::filesystem::path& destination, const std::vector<std::uint8_t>& bytes,
             bool overwrite);
  void commit();

 private:
  struct Staged {
    std::filesystem::path temporary, destination;
  };
  std::vector<Staged> staged_;
};

// The sibling animation of a model: same folder and stem, extension .hva in any letter case.
std::optional<std::filesystem::path> find_sibling_hva(const std::filesystem::path& vxl_path);

// The path an HVA should take beside an output model: OUTPUT with its extension replaced by
// ".hva" (".HVA" when OUTPUT's extension is upper case).
std::filesystem::path hva_path_for(const std::filesystem::path& vxl_path);

}  // namespace voxnorm
