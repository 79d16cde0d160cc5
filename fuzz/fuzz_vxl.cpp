// libFuzzer target for read_vxl: hostile bytes may only ever produce voxnorm::Error, and whatever is
// accepted must write back to a file that reads again and whose rewrite is byte-identical.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "voxnorm/formats.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  voxnorm::Model model;
  try {
    model = voxnorm::read_vxl(std::span(data, size), "fuzz.vxl");
  } catch (const voxnorm::Error&) {
    return 0;  // rejected cleanly: the expected outcome for most inputs
  }
  const std::vector<std::uint8_t> written = voxnorm::write_vxl(model);
  std::vector<std::uint8_t> rewritten;
  try {
    rewritten = voxnorm::write_vxl(voxnorm::read_vxl(written, "fuzz-rewritten.vxl"));
  } catch (const voxnorm::Error&) {
    __builtin_trap();  // the writer produced something its own reader refuses
  }
  if (rewritten != written) __builtin_trap();  // the writer's output is not a fixed point
  return 0;
}
