// Westwood VXL reader and writer (layout: ../shared/docs/vxl-format.md §2, checklist §5).
#include <algorithm>
#include <cstring>

#include "byte_reader.hpp"
#include "voxnorm/formats.hpp"

namespace voxnorm {
namespace {

using detail::ByteReader;
using detail::ByteWriter;

constexpr char vxl_magic[16] = "Voxel Animation";  // 15 characters + NUL
constexpr std::uint64_t palette_block_size = 770;     // remap_start, remap_end, 256 × RGB
constexpr std::uint64_t section_header_size = 28;
constexpr std::uint64_t section_tailer_size = 92;

std::string describe_other_format(std::span<const std::uint8_t> bytes) {
  auto starts = [&](const char* tag) {
    const std::size_t n = std::strlen(tag);
    return bytes.size() >= n && std::memcmp(bytes.data(), tag, n) == 0;
  };
  if (starts("Kvxl")) return " (it starts with 'Kvxl': a KV6 model, not a Westwood VXL)";
  if (starts("VOX ")) return " (it starts with 'VOX ': a MagicaVoxel model, not a Westwood VXL)";
  return " (note: Ace of Spades / Voxlap maps also use the .vxl extension and are a different "
         "format, which voxnorm does not read)";
}

void check_magic(const ByteReader& in, std::span<const std::uint8_t> bytes) {
  const std::size_t n = std::min<std::size_t>(bytes.size(), sizeof vxl_magic);
  // An empty span may have a null data(), which memcmp must not get even for 0 bytes.
  if (n > 0 && std::memcmp(bytes.data(), vxl_magic, n) != 0) {
    in.fail(std::nullopt, {}, 0,
            "not a Westwood VXL model: it does not start with \"Voxel Animation\"" +
                describe_other_format(bytes));
  }
  if (n < sizeof vxl_magic) {
    in.fail(std::nullopt, {}, bytes.size(), "truncated: the file ends inside the 16-byte magic");
  }
}

struct SectionPlacement {
  std::uint64_t lists_begin, lists_end;  // body-relative span of the two offset lists
  std::size_t index;
};

struct SectionContext {
  const ByteReader& in;
  std::size_t index;
  std::string name;
  std::vector<Warning>* warnings;

  [[noreturn]] void fail(std::uint64_t offset, const std::string& message) const {
    in.fail(index, name, offset, message);
  }
  void warn(std::uint64_t offset, const std::string& message) const {
    if (warnings) warnings->push_back({index, offset, message});
  }
};

// Decodes the column data of one section into its grid (vxl-format.md §2.5-2.6).
void read_columns(const SectionContext& ctx, std::uint64_t body_start, std::uint64_t body_end,
                  std::uint64_t start_list, std::uint64_t end_list, std::uint64_t data_start,
                  VoxelGrid& grid) {
  const ByteReader& in = ctx.in;
  const int xs = grid.nx(), ys = grid.ny(), zs = grid.nz();
  std::size_t dup_mismatches = 0, end_mismatches = 0, half_empty = 0;
  std::uint64_t first_dup = 0, first_end = 0, first_half = 0;
  for (int y = 0; y < ys; ++y) {
    for (int x = 0; x < xs; ++x) {
      const std::uint64_t column = static_cast<std::uint64_t>(y) * xs + x;
      const std::int32_t span_start = in.i32(start_list + 4 * column);
      const std::int32_t span_end = in.i32(end_list + 4 * column);
      if (span_start == -1 || span_end == -1) {
        if (span_start != span_end && half_empty++ == 0) first_half = start_list + 4 * column;
        continue;
      }
      if (span_start < 0) {
        ctx.fail(start_list + 4 * column, "column (" + std::to_string(x) + ", " + std::to_string(y) +
                                              ") has a negative span offset " + std::to_string(span_start));
      }
      const std::uint64_t column_begin = data_start + static_cast<std::uint64_t>(span_start);
      std::uint64_t pos = column_begin;
      const std::string where = "column (" + std::to_string(x) + ", " + std::to_string(y) + ")";
      if (pos >= body_end) {
        ctx.fail(start_list + 4 * column, where + " starts at byte " + std::to_string(pos) +
                                              ", outside the body (which ends at byte " +
                                              std::to_string(body_end) + ")");
      }
      int z = 0;
      // Every run that makes progress advances z; runs that do not are bounded too, so a
      // hostile file cannot make a column loop for long.
      int runs_left = 2 * zs + 2;
      while (z < zs) {
        if (runs_left-- == 0) ctx.fail(pos, where + " has more runs than its height allows");
        if (pos + 2 > body_end) {
          ctx.fail(pos, where + " span data runs past the end of the body (byte " +
                            std::to_string(body_end) + ")");
        }
        const int skip = in.u8(pos), count = in.u8(pos + 1);
        if (z + skip + count > zs) {
          ctx.fail(pos, where + " run goes past the column height (z " + std::to_string(z) + " + skip " +
                            std::to_string(skip) + " + count " + std::to_string(count) + " > " +
                            std::to_string(zs) + ")");
        }
        const std::uint64_t voxels_at = pos + 2;
        if (voxels_at + 2ull * count + 1 > body_end) {
          ctx.fail(pos, where + " span data runs past the end of the body (byte " +
                            std::to_string(body_end) + ")");
        }
        z += skip;
        for (int k = 0; k < count; ++k, ++z) {
          grid.set(x, y, z, Voxel{in.u8(voxels_at + 2ull * k), in.u8(voxels_at + 2ull * k + 1)});
        }
        pos = voxels_at + 2ull * count;
        if (in.u8(pos) != count && dup_mismatches++ == 0) first_dup = pos;
        pos += 1;
      }
      const std::uint64_t expected_end = pos - 1 - data_start;
      if (static_cast<std::uint64_t>(span_end) != expected_end && end_mismatches++ == 0) {
        first_end = end_list + 4 * column;
      }
    }
  }
  (void)body_start;
  if (dup_mismatches) {
    ctx.warn(first_dup, std::to_string(dup_mismatches) +
                            " run(s) whose repeated voxel count differs from the count (ignored; "
                            "written back as the count)");
  }
  if (end_mismatches) {
    ctx.warn(first_end, std::to_string(end_mismatches) +
                            " column(s) whose span_end does not match the decoded data (ignored; "
                            "recomputed when written)");
  }
  if (half_empty) {
    ctx.warn(first_half, std::to_string(half_empty) +
                             " column(s) with -1 in only one of span_start/span_end (read as empty)");
  }
}

}  // namespace

Model read_vxl(std::span<const std::uint8_t> bytes, const std::string& source,
               std::vector<Warning>* warnings) {
  const ByteReader in(bytes, source);
  check_magic(in, bytes);
  in.require(16, 16, "the file header");
  const std::uint32_t palette_count = in.u32(16);
  const std::uint32_t section_count = in.u32(20);
  const std::uint32_t tailer_count = in.u32(24);
  const std::uint32_t body_size = in.u32(28);
  const std::uint64_t header_size = 32 + palette_block_size * palette_count;
  in.require(32, header_size - 32, "the palette block(s) of the header");
  if (section_count == 0) in.fail(std::nullopt, {}, 20, "the file declares no sections");
  if (section_count > max_sections) {
    in.fail(std::nullopt, {}, 20,
            "the file declares " + std::to_string(section_count) + " sections (at most " +
                std::to_string(max_sections) + " are allowed)");
  }
  if (tailer_count != section_count) {
    in.fail(std::nullopt, {}, 24,
            "tailer count " + std::to_string(tailer_count) + " differs from section count " +
                std::to_string(section_count));
  }
  const std::uint64_t body_start = header_size + section_header_size * section_count;
  const std::uint64_t tailers_start = body_start + body_size;
  const std::uint64_t expected_size = tailers_start + section_tailer_size * section_count;
  if (bytes.size() < expected_size) {
    in.fail(std::nullopt, {}, bytes.size(),
            "truncated: the header declares " + std::to_string(section_count) + " section(s) and a " +
                std::to_string(body_size) + "-byte body, so the file should be " +
                std::to_string(expected_size) + " bytes, but it ends at byte " +
                std::to_string(bytes.size()));
  }

  Model model;
  model.palettes.resize(palette_count);
  for (std::uint32_t p = 0; p < palette_count; ++p) {
    const std::uint64_t at = 32 + palette_block_size * p;
    model.palettes[p].remap_start = in.u8(at);
    model.palettes[p].remap_end = in.u8(at + 1);
    std::memcpy(model.palettes[p].rgb.data(), in.at(at + 2), 768);
  }
  if (bytes.size() > expected_size) {
    model.trailing_bytes.assign(bytes.begin() + static_cast<std::ptrdiff_t>(expected_size), bytes.end());
    if (warnings) {
      warnings->push_back({std::nullopt, expected_size,
                           std::to_string(model.trailing_bytes.size()) +
                               " byte(s) after the section tailers (kept as they are)"});
    }
  }

  model.sections.resize(section_count);
  std::vector<SectionPlacement> placements;
  for (std::size_t i = 0; i < section_count; ++i) {
    Section& s = model.sections[i];
    const std::uint64_t h = header_size + section_header_size * i;
    std::memcpy(s.raw_name.data(), in.at(h), 16);
    s.number = in.u32(h + 16);
    s.unknown1 = in.u32(h + 20);
    s.unknown2 = in.u32(h + 24);
    const SectionContext ctx{in, i, s.name(), warnings};

    const std::uint64_t t = tailers_start + section_tailer_size * i;
    const std::uint32_t span_start_off = in.u32(t), span_end_off = in.u32(t + 4), span_data_off = in.u32(t + 8);
    s.scale = in.f32(t + 12);
    for (int k = 0; k < 12; ++k) s.transform[k] = in.f32(t + 16 + 4 * k);
    for (int k = 0; k < 3; ++k) s.min_bounds[k] = in.f32(t + 64 + 4 * k);
    for (int k = 0; k < 3; ++k) s.max_bounds[k] = in.f32(t + 76 + 4 * k);
    const int xs = in.u8(t + 88), ys = in.u8(t + 89), zs = in.u8(t + 90);
    s.normal_type = in.u8(t + 91);
    if (xs == 0 || ys == 0 || zs == 0) {
      ctx.fail(t + 88, "section size " + std::to_string(xs) + " x " + std::to_string(ys) + " x " +
                           std::to_string(zs) + " has a zero dimension");
    }
    const std::uint64_t list_bytes = 4ull * xs * ys;
    auto check_in_body = [&](std::uint64_t off, std::uint64_t len, std::uint64_t field, const char* what) {
      if (off > body_size || len > body_size - off) {
        ctx.fail(field, std::string(what) + " at body offset " + std::to_string(off) + " (" +
                            std::to_string(len) + " bytes) lies outside the " +
                            std::to_string(body_size) + "-byte body");
      }
    };
    check_in_body(span_start_off, list_bytes, t, "the span_start list");
    check_in_body(span_end_off, list_bytes, t + 4, "the span_end list");
    check_in_body(span_data_off, 0, t + 8, "the span data");
    // Distinct sections must not share span lists: that is what keeps memory proportional to the
    // file, so it is checked before this section's grid is allocated (pairwise: 2·512 lists at most).
    const SectionPlacement lists[2] = {{span_start_off, span_start_off + list_bytes, i},
                                       {span_end_off, span_end_off + list_bytes, i}};
    for (const SectionPlacement& list : lists) {
      for (const SectionPlacement& earlier : placements) {
        if (list.lists_begin < earlier.lists_end && earlier.lists_begin < list.lists_end) {
          ctx.fail(body_start + list.lists_begin, "the span lists of this section overlap those of section " +
                                                      std::to_string(earlier.index));
        }
      }
    }
    placements.push_back(lists[0]);
    placements.push_back(lists[1]);

    s.grid = VoxelGrid(xs, ys, zs);
    read_columns(ctx, body_start, tailers_start, body_start + span_start_off, body_start + span_end_off,
                 body_start + span_data_off, s.grid);
    if (s.normal_type != 2 && s.normal_type != 4) {
      ctx.warn(t + 91, "unknown normal table type " + std::to_string(s.normal_type) +
                           " (2 = Tiberian Sun, 4 = Red Alert 2)");
    }
  }
  return model;
}

std::vector<std::uint8_t> write_vxl(const Model& model) {
  ByteWriter out;
  out.raw(reinterpret_cast<const std::uint8_t*>(vxl_magic), sizeof vxl_magic);
  out.u32(static_cast<std::uint32_t>(model.palettes.size()));
  out.u32(static_cast<std::uint32_t>(model.sections.size()));
  out.u32(static_cast<std::uint32_t>(model.sections.size()));
  const std::size_t body_size_at = out.size();
  out.u32(0);
  for (const PaletteBlock& p : model.palettes) {
    out.u8(p.remap_start);
    out.u8(p.remap_end);
    out.raw(p.rgb.data(), p.rgb.size());
  }
  for (const Section& s : model.sections) {
    out.raw(s.raw_name.data(), 16);
    out.u32(s.number);
    out.u32(s.unknown1);
    out.u32(s.unknown2);
  }
  const std::size_t body_start = out.size();
  struct Offsets {
    std::uint32_t start, end, data;
  };
  std::vector<Offsets> offsets;
  for (const Section& s : model.sections) {
    const VoxelGrid& g = s.grid;
    const std::size_t columns = static_cast<std::size_t>(g.nx()) * g.ny();
    Offsets o;
    o.start = static_cast<std::uint32_t>(out.size() - body_start);
    o.end = static_cast<std::uint32_t>(o.start + 4 * columns);
    o.data = static_cast<std::uint32_t>(o.end + 4 * columns);
    offsets.push_back(o);
    const std::size_t start_list = out.size(), end_list = start_list + 4 * columns;
    out.bytes().resize(out.size() + 8 * columns);
    const std::size_t data_start = out.size();
    for (int y = 0; y < g.ny(); ++y) {
      for (int x = 0; x < g.nx(); ++x) {
        const std::size_t column = static_cast<std::size_t>(y) * g.nx() + x;
        const std::size_t column_begin = out.size();
        int z = 0;
        bool any = false;
        while (z < g.nz()) {
          int skip = 0;
          while (z + skip < g.nz() && !g.solid(x, y, z + skip)) ++skip;
          if (z + skip == g.nz()) {
            if (any) {  // trailing (skip, 0, 0) only when the top of a non-empty column is empty
              out.u8(static_cast<std::uint8_t>(skip));
              out.u8(0);
              out.u8(0);
            }
            break;
          }
          int count = 0;
          while (z + skip + count < g.nz() && g.solid(x, y, z + skip + count)) ++count;
          out.u8(static_cast<std::uint8_t>(skip));
          out.u8(static_cast<std::uint8_t>(count));
          for (int k = 0; k < count; ++k) {
            const Voxel& v = g.at(x, y, z + skip + k);
            out.u8(v.colour);
            out.u8(v.normal);
          }
          out.u8(static_cast<std::uint8_t>(count));
          any = true;
          z += skip + count;
        }
        if (any) {
          out.put_i32(start_list + 4 * column, static_cast<std::int32_t>(column_begin - data_start));
          out.put_i32(end_list + 4 * column, static_cast<std::int32_t>(out.size() - 1 - data_start));
        } else {
          out.put_i32(start_list + 4 * column, -1);
          out.put_i32(end_list + 4 * column, -1);
        }
      }
    }
  }
  out.put_u32(body_size_at, static_cast<std::uint32_t>(out.size() - body_start));
  for (std::size_t i = 0; i < model.sections.size(); ++i) {
    const Section& s = model.sections[i];
    out.u32(offsets[i].start);
    out.u32(offsets[i].end);
    out.u32(offsets[i].data);
    out.f32(s.scale);
    for (float f : s.transform) out.f32(f);
    for (float f : s.min_bounds) out.f32(f);
    for (float f : s.max_bounds) out.f32(f);
    out.u8(static_cast<std::uint8_t>(s.grid.nx()));
    out.u8(static_cast<std::uint8_t>(s.grid.ny()));
    out.u8(static_cast<std::uint8_t>(s.grid.nz()));
    out.u8(s.normal_type);
  }
  out.raw(model.trailing_bytes.data(), model.trailing_bytes.size());
  return std::move(out.bytes());
}

}  // namespace voxnorm
