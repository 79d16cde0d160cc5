// The one error type of the library: bad input or failed I/O, with where it happened.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

namespace voxnorm {

// Thrown for any input the library refuses. `what()` is a complete, human message:
// "FILE: section 2 'BODY': byte 1234: span data runs past the column height (z 30 + 4 > 32)".
class Error : public std::runtime_error {
 public:
  enum class Kind { invalid_input, io_read, io_write };

  Error(Kind kind, std::string file, std::optional<std::size_t> section, std::string section_name,
        std::optional<std::uint64_t> offset, std::string message);

  Kind kind() const { return kind_; }
  const std::string& file() const { return file_; }
  std::optional<std::size_t> section() const { return section_; }
  std::optional<std::uint64_t> offset() const { return offset_; }
  const std::string& message() const { return message_; }

 private:
  Kind kind_;
  std::string file_;
  std::optional<std::size_t> section_;
  std::string section_name_;
  std::optional<std::uint64_t> offset_;
  std::string message_;
};

// A non-fatal finding while reading (the file is still usable): same "where" as Error.
struct Warning {
  std::optional<std::size_t> section;
  std::optional<std::uint64_t> offset;
  std::string message;
};

}  // namespace voxnorm
