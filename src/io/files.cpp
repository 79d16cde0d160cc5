// Bounded file reads and all-or-nothing writes (temporary file beside the destination + rename).
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>

#include "voxnorm/error.hpp"
#include "voxnorm/files.hpp"

namespace voxnorm {
namespace fs = std::filesystem;

namespace {
[[noreturn]] void io_fail(Error::Kind kind, const fs::path& path, const std::string& message) {
  throw Error(kind, path.string(), std::nullopt, {}, std::nullopt, message);
}
}  // namespace

std::vector<std::uint8_t> read_file(const fs::path& path, std::uint64_t max_bytes) {
  std::error_code ec;
  const auto status = fs::status(path, ec);
  if (ec || !fs::exists(status)) io_fail(Error::Kind::io_read, path, "cannot open: no such file");
  if (fs::is_directory(status)) io_fail(Error::Kind::io_read, path, "cannot read: it is a folder");
  std::ifstream in(path, std::ios::binary);
  if (!in) io_fail(Error::Kind::io_read, path, std::string("cannot open: ") + std::strerror(errno));
  std::vector<std::uint8_t> bytes;
  char buffer[1 << 16];
  while (in) {
    in.read(buffer, sizeof buffer);
    const auto got = static_cast<std::size_t>(in.gcount());
    if (bytes.size() + got > max_bytes) {
      io_fail(Error::Kind::io_read, path, "file is larger than " + std::to_string(max_bytes) + " bytes");
    }
    bytes.insert(bytes.end(), buffer, buffer + got);
  }
  if (in.bad()) io_fail(Error::Kind::io_read, path, "read error");
  return bytes;
}

AtomicWriteBatch::~AtomicWriteBatch() {
  for (const Staged& s : staged_) {
    std::error_code ec;
    fs::remove(s.temporary, ec);
  }
}

void AtomicWriteBatch::stage(const fs::path& destination, const std::vector<std::uint8_t>& bytes,
                             bool overwrite) {
  std::error_code ec;
  if (!overwrite && fs::exists(fs::symlink_status(destination, ec))) {
    io_fail(Error::Kind::io_write, destination, "already exists (use --force to overwrite it)");
  }
  if (fs::is_directory(destination, ec)) io_fail(Error::Kind::io_write, destination, "is a folder");
  fs::path folder = destination.parent_path();
  if (folder.empty()) folder = ".";
  // (Appended piecewise: GCC 12 warns falsely (-Wrestrict) on "." + std::string.)
  std::string temporary_name(".");
  temporary_name.append(destination.filename().string()).append(".voxnorm-XXXXXX");
  std::string pattern = (folder / temporary_name).string();
  const int fd = ::mkstemp(pattern.data());
  if (fd < 0) io_fail(Error::Kind::io_write, destination, std::string("cannot create a temporary file: ") + std::strerror(errno));
  staged_.push_back({pattern, destination});
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string why = std::strerror(errno);
      ::close(fd);
      io_fail(Error::Kind::io_write, destination, "cannot write: " + why);
    }
    done += static_cast<std::size_t>(n);
  }
  // Regular permissions (mkstemp creates 0600); the umask still applies.
  const mode_t mask = ::umask(0);
  ::umask(mask);
  ::fchmod(fd, 0666 & ~mask);
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    io_fail(Error::Kind::io_write, destination, std::string("cannot write: ") + std::strerror(errno));
  }
}

void AtomicWriteBatch::commit() {
  for (std::size_t i = 0; i < staged_.size(); ++i) {
    if (::rename(staged_[i].temporary.c_str(), staged_[i].destination.c_str()) != 0) {
      const std::string why = std::strerror(errno);
      io_fail(Error::Kind::io_write, staged_[i].destination, "cannot move the finished file into place: " + why);
    }
    staged_[i].temporary.clear();
  }
  staged_.clear();
}

std::optional<fs::path> find_sibling_hva(const fs::path& vxl_path) {
  for (const char* ext : {".hva", ".HVA", ".Hva"}) {
    fs::path candidate = vxl_path;
    candidate.replace_extension(ext);
    std::error_code ec;
    if (fs::is_regular_file(candidate, ec)) return candidate;
  }
  // Any other letter case: scan the folder.
  std::error_code ec;
  fs::path folder = vxl_path.parent_path();
  if (folder.empty()) folder = ".";
  const std::string stem = vxl_path.stem().string();
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    const fs::path& p = entry.path();
    std::string ext = p.extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (ext == ".hva" && p.stem().string() == stem && entry.is_regular_file(ec)) return p;
  }
  return std::nullopt;
}

fs::path hva_path_for(const fs::path& vxl_path) {
  fs::path out = vxl_path;
  const std::string ext = vxl_path.extension().string();
  const bool upper = ext.size() > 1 && std::all_of(ext.begin() + 1, ext.end(), [](char c) { return std::isupper(static_cast<unsigned char>(c)); });
  out.replace_extension(upper ? ".HVA" : ".hva");
  return out;
}

}  // namespace voxnorm
