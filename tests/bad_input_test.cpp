// Hostile and damaged VXL/HVA input: every rejection is a voxnorm::Error that says where, nothing
// crashes or allocates without bound, and the lenient cases (warnings, kept bytes) really are lenient.
#include <array>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <new>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <typeinfo>
#include <vector>

#include "test_support.hpp"

// A budget on what operator new is asked for while an AllocationBudget is alive. Bytes are counted as
// requested (frees do not refund them), and a request past the budget throws std::bad_alloc, so a reader
// that would allocate gigabytes for a tiny hostile file fails its test instead of exhausting the machine.
// The tests are single-threaded, so plain variables suffice.
namespace {
bool budget_active = false;
std::size_t budget_left = 0;
}  // namespace

// noinline: once GCC inlines these into callers it pairs a new-expression with free() and warns
// (-Wmismatched-new-delete), although malloc/free is exactly the pairing used here.
[[gnu::noinline]] void* operator new(std::size_t size) {
  if (budget_active) {
    if (size > budget_left) throw std::bad_alloc();
    budget_left -= size;
  }
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void* operator new[](std::size_t size) { return ::operator new(size); }
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace voxnorm {
namespace {

using Bytes = std::vector<std::uint8_t>;

class AllocationBudget {
 public:
  explicit AllocationBudget(std::size_t bytes) {
    budget_left = bytes;
    budget_active = true;
  }
  ~AllocationBudget() { budget_active = false; }
  AllocationBudget(const AllocationBudget&) = delete;
  AllocationBudget& operator=(const AllocationBudget&) = delete;
};

// Generous for the small models here (their grids are a few hundred bytes), far below "gigabytes".
constexpr std::size_t read_budget = 64u << 20;

// File layout of what write_vxl produces (one palette block), vxl-format.md §2.1.
constexpr std::size_t file_header_size = 802;
constexpr std::size_t section_header_size = 28;
constexpr std::size_t tailer_size = 92;

std::uint32_t get_u32(const Bytes& b, std::size_t at) {
  return static_cast<std::uint32_t>(b[at]) | static_cast<std::uint32_t>(b[at + 1]) << 8 |
         static_cast<std::uint32_t>(b[at + 2]) << 16 | static_cast<std::uint32_t>(b[at + 3]) << 24;
}
std::int32_t get_i32(const Bytes& b, std::size_t at) { return static_cast<std::int32_t>(get_u32(b, at)); }
void put_u32(Bytes& b, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + i] = static_cast<std::uint8_t>(v >> (8 * i));
}
void put_i32(Bytes& b, std::size_t at, std::int32_t v) { put_u32(b, at, static_cast<std::uint32_t>(v)); }

struct VxlLayout {
  std::size_t sections, body_start, body_size, tailers_start;
  std::size_t tailer(std::size_t i) const { return tailers_start + tailer_size * i; }
};

VxlLayout layout_of(const Bytes& b) {
  VxlLayout l;
  l.sections = get_u32(b, 20);
  l.body_size = get_u32(b, 28);
  l.body_start = file_header_size + section_header_size * l.sections;
  l.tailers_start = l.body_start + l.body_size;
  return l;
}

// Absolute positions of one section's lists and data, read back from its tailer.
struct SectionLayout {
  std::size_t tailer, start_list, end_list, data_start;
  int xs, ys, zs;
  std::size_t start_entry(std::size_t column) const { return start_list + 4 * column; }
};

SectionLayout section_layout(const Bytes& b, std::size_t i) {
  const VxlLayout l = layout_of(b);
  const std::size_t t = l.tailer(i);
  return {t, l.body_start + get_u32(b, t), l.body_start + get_u32(b, t + 4), l.body_start + get_u32(b, t + 8),
          b[t + 88], b[t + 89], b[t + 90]};
}

std::size_t column_begin(const Bytes& b, const SectionLayout& s, std::size_t column) {
  return s.data_start + static_cast<std::size_t>(get_i32(b, s.start_entry(column)));
}

// small_model() plus a smaller second section, so that per-section errors can be told apart. In both
// sections column 0 is empty and column 1 is not; the last column of TURRET ends with a (skip, 0, 0)
// record, which is therefore the last thing in the body.
Model two_section_model() {
  Model m = test::small_model();
  Section turret;
  turret.set_name("TURRET");
  turret.number = 1;
  turret.unknown2 = 2;
  turret.min_bounds = {-1.5f, -1, 0};
  turret.max_bounds = {1.5f, 1, 5};
  turret.grid = VoxelGrid(3, 2, 5);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 3; ++x)
      for (int z = 0; z < 5; ++z)
        if ((x + y + z) % 2 == 0 && !(x == 0 && y == 0))
          turret.grid.set(x, y, z,
                          Voxel{static_cast<std::uint8_t>(100 + z), static_cast<std::uint8_t>(200 + x)});
  m.sections.push_back(turret);
  return m;
}

Animation small_animation(std::uint32_t frames = 3, std::size_t sections = 2) {
  Animation a;
  std::memcpy(a.raw_name.data(), "N:\\RA2\\ASSETS\\C", 15);
  a.frame_count = frames;
  a.raw_section_names.resize(sections);
  for (std::size_t s = 0; s < sections; ++s) {
    const std::string name = "SECTION" + std::to_string(s);
    std::memcpy(a.raw_section_names[s].data(), name.data(), name.size());
  }
  for (std::uint32_t f = 0; f < frames; ++f) {
    for (std::size_t s = 0; s < sections; ++s) {
      a.matrices.push_back({1, 0, 0, static_cast<float>(f), 0, 1, 0, static_cast<float>(s), 0, 0, 1, 0.5f});
    }
  }
  return a;
}

::testing::AssertionResult contains(const std::string& text, const std::string& part) {
  if (text.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << text << "\" does not contain \"" << part << "\"";
}

// Runs `read`, which must throw an invalid_input voxnorm::Error naming `source`, and returns it. When
// nothing is thrown the failure is recorded and a placeholder without section or offset comes back.
template <typename Read>
Error expect_rejected(const std::string& source, Read&& read) {
  try {
    AllocationBudget budget(read_budget);
    read();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), Error::Kind::invalid_input) << e.what();
    EXPECT_EQ(e.file(), source);
    EXPECT_TRUE(contains(e.what(), source));
    return e;
  }
  ADD_FAILURE() << source << " was accepted";
  return Error(Error::Kind::invalid_input, source, std::nullopt, {}, std::nullopt, "<accepted>");
}

Error expect_vxl_rejected(std::span<const std::uint8_t> bytes, const std::string& source = "hostile.vxl") {
  return expect_rejected(source, [&] { read_vxl(bytes, source); });
}

Error expect_hva_rejected(std::span<const std::uint8_t> bytes, const std::string& source = "hostile.hva") {
  return expect_rejected(source, [&] { read_hva(bytes, source); });
}

bool same_voxels(const Model& a, const Model& b) {
  if (a.sections.size() != b.sections.size()) return false;
  for (std::size_t i = 0; i < a.sections.size(); ++i) {
    const VoxelGrid& ga = a.sections[i].grid;
    const VoxelGrid& gb = b.sections[i].grid;
    if (ga.nx() != gb.nx() || ga.ny() != gb.ny() || ga.nz() != gb.nz()) return false;
    if (ga.occupancy().cells() != gb.occupancy().cells()) return false;
    if (ga.voxels().cells() != gb.voxels().cells()) return false;
  }
  return true;
}

// Whatever a reader accepts, the writer's output must be a fixed point: write, read, write again.
void expect_vxl_writer_fixed_point(const Model& model) {
  const Bytes once = write_vxl(model);
  try {
    const Bytes twice = write_vxl(read_vxl(once, "rewritten.vxl"));
    EXPECT_TRUE(once == twice) << "write_vxl output changed on a second round trip";
  } catch (const Error& e) {
    ADD_FAILURE() << "the writer produced a file its reader rejects: " << e.what();
  }
}

void expect_hva_writer_fixed_point(const Animation& animation) {
  const Bytes once = write_hva(animation);
  try {
    const Bytes twice = write_hva(read_hva(once, "rewritten.hva"));
    EXPECT_TRUE(once == twice) << "write_hva output changed on a second round trip";
  } catch (const Error& e) {
    ADD_FAILURE() << "the writer produced a file its reader rejects: " << e.what();
  }
}

// The allocation guard must work in every build (sanitizers bring their own operator new), or the
// "allocates little" tests below would pass vacuously.
TEST(AllocationBudgetSelfTest, RefusesRequestsPastTheBudget) {
  bool refused = false;
  {
    AllocationBudget budget(1000);
    try {
      ::operator delete(::operator new(2000));
    } catch (const std::bad_alloc&) {
      refused = true;
    }
  }
  EXPECT_TRUE(refused);
}

// ---- truncation -------------------------------------------------------------------------------

TEST(VxlRejects, EveryTruncation) {
  const Bytes full = write_vxl(two_section_model());
  ASSERT_NO_THROW(read_vxl(full, "full.vxl"));
  for (std::size_t length = 0; length < full.size(); ++length) {
    const std::string source = "cut-" + std::to_string(length) + ".vxl";
    const Error e = expect_vxl_rejected(std::span(full.data(), length), source);
    // The size check comes before any section is looked at, and nothing past the end is blamed.
    EXPECT_EQ(e.section(), std::nullopt) << e.what();
    ASSERT_TRUE(e.offset().has_value()) << e.what();
    EXPECT_LE(*e.offset(), length) << e.what();
  }
}

TEST(VxlRejects, EmptyInputWithoutStorage) {
  const Error e = expect_vxl_rejected(std::span<const std::uint8_t>{}, "nothing.vxl");
  EXPECT_EQ(e.offset(), std::uint64_t{0});
}

TEST(HvaRejects, EveryTruncation) {
  const Bytes full = write_hva(small_animation());
  ASSERT_NO_THROW(read_hva(full, "full.hva"));
  for (std::size_t length = 0; length < full.size(); ++length) {
    const std::string source = "cut-" + std::to_string(length) + ".hva";
    const Error e = expect_hva_rejected(std::span(full.data(), length), source);
    ASSERT_TRUE(e.offset().has_value()) << e.what();
    EXPECT_LE(*e.offset(), length) << e.what();
  }
  expect_hva_rejected(std::span<const std::uint8_t>{}, "nothing.hva");
}

// ---- not a Westwood VXL -----------------------------------------------------------------------

TEST(VxlRejects, WrongMagicMentionsAceOfSpades) {
  Bytes bytes = write_vxl(two_section_model());
  bytes[6] = 'a';  // "Voxel animation"
  const Error e = expect_vxl_rejected(bytes, "damaged-magic.vxl");
  EXPECT_TRUE(contains(e.what(), "not a Westwood VXL"));
  EXPECT_TRUE(contains(e.what(), "Ace of Spades"));
  EXPECT_EQ(e.section(), std::nullopt);
  EXPECT_EQ(e.offset(), std::uint64_t{0});
}

TEST(VxlRejects, AceOfSpadesLikeRandomBytes) {
  // Voxlap maps have no header at all: column data from the first byte.
  std::mt19937 rng(0x0ACE);
  Bytes bytes(64 * 1024);
  for (auto& b : bytes) b = static_cast<std::uint8_t>(rng());
  if (bytes[0] == 'V') bytes[0] = 'v';
  const Error e = expect_vxl_rejected(bytes, "map.vxl");
  EXPECT_TRUE(contains(e.what(), "not a Westwood VXL"));
  EXPECT_TRUE(contains(e.what(), "Ace of Spades"));
  EXPECT_EQ(e.offset(), std::uint64_t{0});
}

TEST(VxlRejects, KvxlPrefixIsNamedAsKv6) {
  Bytes bytes = {'K', 'v', 'x', 'l', 4, 0, 0, 0, 4, 0, 0, 0, 4, 0, 0, 0};
  bytes.resize(1000, 0);
  const Error e = expect_vxl_rejected(bytes, "model.kv6");
  EXPECT_TRUE(contains(e.what(), "not a Westwood VXL"));
  EXPECT_TRUE(contains(e.what(), "'Kvxl'"));
  EXPECT_TRUE(contains(e.what(), "KV6"));
}

TEST(VxlRejects, VoxPrefixIsNamedAsMagicaVoxel) {
  Bytes bytes = {'V', 'O', 'X', ' ', 150, 0, 0, 0, 'M', 'A', 'I', 'N'};
  bytes.resize(1000, 0);
  const Error e = expect_vxl_rejected(bytes, "model.vox");
  EXPECT_TRUE(contains(e.what(), "not a Westwood VXL"));
  EXPECT_TRUE(contains(e.what(), "'VOX '"));
  EXPECT_TRUE(contains(e.what(), "MagicaVoxel"));
}

// ---- tailer offsets -----------------------------------------------------------------------------

// Sets one of the three tailer offsets of section 1 and expects that field to be blamed.
void expect_tailer_offset_rejected(std::size_t field, std::uint32_t value) {
  Bytes bytes = write_vxl(two_section_model());
  const std::size_t t = layout_of(bytes).tailer(1);
  put_u32(bytes, t + field, value);
  const Error e = expect_vxl_rejected(bytes);
  EXPECT_EQ(e.section(), 1u) << e.what();
  EXPECT_EQ(e.offset(), std::uint64_t{t + field}) << e.what();
  EXPECT_TRUE(contains(e.what(), "outside the"));
  EXPECT_TRUE(contains(e.what(), "TURRET"));
}

TEST(VxlRejects, SpanStartListOutsideBody) {
  const std::uint32_t body_size = layout_of(write_vxl(two_section_model())).body_size;
  expect_tailer_offset_rejected(0, body_size + 1);
  expect_tailer_offset_rejected(0, body_size - 4);  // starts inside, ends outside
  expect_tailer_offset_rejected(0, 0xFFFFFFF0u);   // offset + length would wrap a 32-bit sum
}

TEST(VxlRejects, SpanEndListOutsideBody) {
  const std::uint32_t body_size = layout_of(write_vxl(two_section_model())).body_size;
  expect_tailer_offset_rejected(4, body_size + 1);
  expect_tailer_offset_rejected(4, body_size - 4);
  expect_tailer_offset_rejected(4, 0xFFFFFFFFu);
}

TEST(VxlRejects, SpanDataOffsetOutsideBody) {
  const std::uint32_t body_size = layout_of(write_vxl(two_section_model())).body_size;
  expect_tailer_offset_rejected(8, body_size + 1);
  expect_tailer_offset_rejected(8, 0xFFFFFFFFu);
}

// ---- column data --------------------------------------------------------------------------------

TEST(VxlRejects, ColumnStartPastBody) {
  for (const std::int32_t span_start : {100000, 0x7FFFFFFF}) {
    Bytes bytes = write_vxl(two_section_model());
    const SectionLayout s = section_layout(bytes, 0);
    put_i32(bytes, s.start_entry(1), span_start);
    const Error e = expect_vxl_rejected(bytes);
    EXPECT_EQ(e.section(), 0u) << e.what();
    EXPECT_EQ(e.offset(), std::uint64_t{s.start_entry(1)}) << e.what();
    EXPECT_TRUE(contains(e.what(), "BODY"));
    EXPECT_TRUE(contains(e.what(), "column (1, 0)"));
  }
}

TEST(VxlRejects, ColumnStartJustPastBodyEnd) {
  // One byte past the last byte of the body is the first byte of the tailers: still outside.
  Bytes bytes = write_vxl(two_section_model());
  const VxlLayout l = layout_of(bytes);
  const SectionLayout s = section_layout(bytes, 1);
  put_i32(bytes, s.start_entry(1), static_cast<std::int32_t>(l.tailers_start - s.data_start));
  const Error e = expect_vxl_rejected(bytes);
  EXPECT_EQ(e.section(), 1u) << e.what();
  EXPECT_EQ(e.offset(), std::uint64_t{s.start_entry(1)}) << e.what();
}

TEST(VxlRejects, NegativeSpanStartOtherThanMinusOne) {
  for (const std::int32_t span_start : {-2, -1000, INT32_MIN}) {
    Bytes bytes = write_vxl(two_section_model());
    const SectionLayout s = section_layout(bytes, 1);
    put_i32(bytes, s.start_entry(2), span_start);
    const Error e = expect_vxl_rejected(bytes);
    EXPECT_EQ(e.section(), 1u) << e.what();
    EXPECT_EQ(e.offset(), std::uint64_t{s.start_entry(2)}) << e.what();
    EXPECT_TRUE(contains(e.what(), "negative"));
  }
}

TEST(VxlRejects, RunPastColumnHeight) {
  Bytes bytes = write_vxl(two_section_model());
  const SectionLayout s = section_layout(bytes, 0);
  const std::size_t run = column_begin(bytes, s, 1);
  // Column (1, 0) of BODY starts with (skip 0, count 2); a count of zs + 1 cannot fit.
  ASSERT_EQ(bytes[run], 0);
  ASSERT_EQ(bytes[run + 1], 2);
  bytes[run + 1] = static_cast<std::uint8_t>(s.zs + 1);
  const Error e = expect_vxl_rejected(bytes);
  EXPECT_EQ(e.section(), 0u) << e.what();
  EXPECT_EQ(e.offset(), std::uint64_t{run}) << e.what();
  EXPECT_TRUE(contains(e.what(), "column height"));

  // A skip alone that overshoots, with a count that would otherwise be fine.
  bytes = write_vxl(two_section_model());
  bytes[run] = static_cast<std::uint8_t>(s.zs);
  const Error skip_error = expect_vxl_rejected(bytes);
  EXPECT_EQ(skip_error.section(), 0u) << skip_error.what();
  EXPECT_EQ(skip_error.offset(), std::uint64_t{run}) << skip_error.what();
}

TEST(VxlRejects, SpanDataPastBodyEnd) {
  // Drop the body's last byte (the final 0 of TURRET's last column) and shrink body_size to match:
  // the file is consistent, but that column's last run now ends outside the body.
  Bytes bytes = write_vxl(two_section_model());
  const VxlLayout l = layout_of(bytes);
  const SectionLayout s = section_layout(bytes, 1);
  const std::size_t last_column = column_begin(bytes, s, static_cast<std::size_t>(s.xs * s.ys - 1));
  bytes.erase(bytes.begin() + static_cast<std::ptrdiff_t>(l.tailers_start - 1));
  put_u32(bytes, 28, static_cast<std::uint32_t>(l.body_size - 1));
  const Error e = expect_vxl_rejected(bytes);
  EXPECT_EQ(e.section(), 1u) << e.what();
  ASSERT_TRUE(e.offset().has_value());
  EXPECT_GE(*e.offset(), last_column) << e.what();
  EXPECT_LT(*e.offset(), l.tailers_start - 1) << e.what();
  EXPECT_TRUE(contains(e.what(), "past the end of the body"));

  // A column that starts on the very last byte of the body cannot even hold (skip, count).
  bytes = write_vxl(two_section_model());
  put_i32(bytes, s.start_entry(1), static_cast<std::int32_t>(l.tailers_start - 1 - s.data_start));
  const Error tiny = expect_vxl_rejected(bytes);
  EXPECT_EQ(tiny.section(), 1u) << tiny.what();
  EXPECT_EQ(tiny.offset(), std::uint64_t{l.tailers_start - 1}) << tiny.what();
}

// ---- section sizes ------------------------------------------------------------------------------

void expect_zero_size_rejected(std::size_t axis) {
  Bytes bytes = write_vxl(two_section_model());
  const std::size_t t = layout_of(bytes).tailer(1);
  bytes[t + 88 + axis] = 0;
  const Error e = expect_vxl_rejected(bytes);
  EXPECT_EQ(e.section(), 1u) << e.what();
  EXPECT_EQ(e.offset(), std::uint64_t{t + 88}) << e.what();
  EXPECT_TRUE(contains(e.what(), "zero dimension"));
}

TEST(VxlRejects, ZeroSizeX) { expect_zero_size_rejected(0); }
TEST(VxlRejects, ZeroSizeY) { expect_zero_size_rejected(1); }
TEST(VxlRejects, ZeroSizeZ) { expect_zero_size_rejected(2); }

// ---- header counts ------------------------------------------------------------------------------

TEST(VxlRejects, AbsurdSectionCounts) {
  for (const std::uint32_t count : {0xFFFFFFFFu, 0x80000000u, max_sections + 1, 0u}) {
    for (const bool tailers_agree : {true, false}) {
      Bytes bytes = write_vxl(two_section_model());
      put_u32(bytes, 20, count);
      if (tailers_agree) put_u32(bytes, 24, count);
      const Error e = expect_vxl_rejected(bytes, "count-" + std::to_string(count) + ".vxl");
      EXPECT_EQ(e.section(), std::nullopt) << e.what();
      EXPECT_EQ(e.offset(), std::uint64_t{20}) << e.what();
    }
  }
}

TEST(VxlRejects, TailerCountDiffersFromSectionCount) {
  for (const std::uint32_t tailers : {1u, 3u, 0u, 0xFFFFFFFFu}) {
    Bytes bytes = write_vxl(two_section_model());
    put_u32(bytes, 24, tailers);
    const Error e = expect_vxl_rejected(bytes);
    EXPECT_EQ(e.offset(), std::uint64_t{24}) << e.what();
    EXPECT_TRUE(contains(e.what(), "tailer count"));
  }
}

TEST(VxlRejects, BodySizeBeyondFile) {
  for (const std::uint32_t body_size : {0xFFFFFFFFu, 0x7FFFFFFFu, 1u << 30}) {
    Bytes bytes = write_vxl(two_section_model());
    put_u32(bytes, 28, body_size);
    const Error e = expect_vxl_rejected(bytes);
    EXPECT_EQ(e.offset(), std::uint64_t{bytes.size()}) << e.what();
    EXPECT_TRUE(contains(e.what(), "truncated"));
  }
  // Off by one: the tailers would end one byte past the file.
  Bytes bytes = write_vxl(two_section_model());
  put_u32(bytes, 28, get_u32(bytes, 28) + 1);
  EXPECT_TRUE(contains(expect_vxl_rejected(bytes).what(), "truncated"));
}

TEST(VxlRejects, AbsurdPaletteCount) {
  for (const std::uint32_t palettes : {0xFFFFFFFFu, 1000000u, 2u}) {
    Bytes bytes = write_vxl(two_section_model());
    put_u32(bytes, 16, palettes);
    const Error e = expect_vxl_rejected(bytes);
    EXPECT_EQ(e.section(), std::nullopt) << e.what();
    ASSERT_TRUE(e.offset().has_value());
    EXPECT_LE(*e.offset(), bytes.size()) << e.what();
  }
}

// ---- sections sharing span lists ----------------------------------------------------------------

TEST(VxlRejects, SectionsSharingSpanLists) {
  Bytes bytes = write_vxl(two_section_model());
  const VxlLayout l = layout_of(bytes);
  // TURRET's tailer gets BODY's offsets and size: both sections decode the same columns.
  std::memcpy(&bytes[l.tailer(1)], &bytes[l.tailer(0)], 12);
  std::memcpy(&bytes[l.tailer(1) + 88], &bytes[l.tailer(0) + 88], 3);
  const Error e = expect_vxl_rejected(bytes);
  EXPECT_EQ(e.section(), 1u) << e.what();
  ASSERT_TRUE(e.offset().has_value());
  EXPECT_GE(*e.offset(), l.body_start) << e.what();
  EXPECT_LT(*e.offset(), l.tailers_start) << e.what();
  EXPECT_TRUE(contains(e.what(), "overlap"));
}

TEST(VxlRejects, PartlyOverlappingSpanLists) {
  Bytes bytes = write_vxl(two_section_model());
  const VxlLayout l = layout_of(bytes);
  // TURRET's span_start list begins 4 bytes into BODY's span_end list.
  put_u32(bytes, l.tailer(1), get_u32(bytes, l.tailer(0) + 4) + 4);
  const Error e = expect_vxl_rejected(bytes);
  EXPECT_EQ(e.section(), 1u) << e.what();
  EXPECT_TRUE(contains(e.what(), "overlap"));
}

// `copies` sections that all point at the lists of one empty 255 x 255 x 255 section. The file is about
// half a megabyte; decoding every copy would allocate ~50 MB per section, 25 GB for 512 of them.
Bytes sections_sharing_huge_lists(std::uint32_t copies) {
  Model one = test::small_model();
  one.sections[0].set_name("HUGE");
  one.sections[0].grid = VoxelGrid(255, 255, 255);
  const Bytes single = write_vxl(one);
  const VxlLayout l = layout_of(single);
  const auto at = [&](std::size_t offset) { return single.begin() + static_cast<std::ptrdiff_t>(offset); };
  Bytes out(at(0), at(file_header_size));
  put_u32(out, 20, copies);
  put_u32(out, 24, copies);
  for (std::uint32_t i = 0; i < copies; ++i) {
    out.insert(out.end(), at(file_header_size), at(l.body_start));
    put_u32(out, out.size() - 12, i);  // section number
  }
  out.insert(out.end(), at(l.body_start), at(l.tailers_start));
  for (std::uint32_t i = 0; i < copies; ++i) out.insert(out.end(), at(l.tailers_start), single.end());
  return out;
}

TEST(VxlRejects, ManySectionsSharingHugeSpanListsAllocateLittle) {
  const Bytes control = sections_sharing_huge_lists(1);
  {
    AllocationBudget budget(128u << 20);
    EXPECT_NO_THROW(read_vxl(control, "one-huge.vxl"));
  }
  const Bytes bomb = sections_sharing_huge_lists(max_sections);
  ASSERT_LT(bomb.size(), 1u << 20);
  try {
    AllocationBudget budget(128u << 20);  // room for one huge grid, not for two
    read_vxl(bomb, "bomb.vxl");
    ADD_FAILURE() << "bomb.vxl was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), Error::Kind::invalid_input);
    EXPECT_EQ(e.section(), 1u) << e.what();
    EXPECT_TRUE(contains(e.what(), "bomb.vxl"));
    EXPECT_TRUE(contains(e.what(), "overlap"));
  } catch (const std::bad_alloc&) {
    ADD_FAILURE() << "reading bomb.vxl asked for more than 128 MiB before rejecting it";
  }
}

// ---- HVA sizes ----------------------------------------------------------------------------------

TEST(HvaRejects, OneByteTooMany) {
  Bytes bytes = write_hva(small_animation());
  const std::size_t expected = bytes.size();
  bytes.push_back(0);
  const Error e = expect_hva_rejected(bytes);
  EXPECT_EQ(e.offset(), std::uint64_t{expected}) << e.what();
  EXPECT_TRUE(contains(e.what(), "size mismatch"));
  EXPECT_TRUE(contains(e.what(), std::to_string(expected)));
}

TEST(HvaRejects, OneByteTooFew) {
  Bytes bytes = write_hva(small_animation());
  bytes.pop_back();
  const Error e = expect_hva_rejected(bytes);
  EXPECT_EQ(e.offset(), std::uint64_t{bytes.size()}) << e.what();
  EXPECT_TRUE(contains(e.what(), "size mismatch"));
}

TEST(HvaRejects, HugeFrameCount) {
  for (const std::uint32_t frames : {0xFFFFFFFFu, 0x80000000u, 4u}) {
    Bytes bytes = write_hva(small_animation());
    put_u32(bytes, 16, frames);
    const Error e = expect_hva_rejected(bytes);
    ASSERT_TRUE(e.offset().has_value());
    EXPECT_LE(*e.offset(), bytes.size()) << e.what();
    EXPECT_TRUE(contains(e.what(), "size mismatch"));
  }
}

TEST(HvaRejects, HugeSectionCount) {
  for (const std::uint32_t sections : {0xFFFFFFFFu, 0x10000000u, 3u}) {
    Bytes bytes = write_hva(small_animation());
    put_u32(bytes, 20, sections);
    const Error e = expect_hva_rejected(bytes);
    ASSERT_TRUE(e.offset().has_value());
    EXPECT_LE(*e.offset(), bytes.size()) << e.what();
  }
  // Both counts huge: 48·F·S overflows 64 bits unless the check is written with care.
  Bytes bytes = write_hva(small_animation());
  put_u32(bytes, 16, 0xFFFFFFFFu);
  put_u32(bytes, 20, 0xFFFFFFFFu);
  expect_hva_rejected(bytes);
}

// ---- random corruption --------------------------------------------------------------------------

// Positions worth mutating more often than the palette: everything but the 768 RGB bytes.
std::vector<std::size_t> structural_positions(const Bytes& vxl) {
  std::vector<std::size_t> positions;
  for (std::size_t i = 0; i < vxl.size(); ++i) {
    if (i < 34 || i >= file_header_size) positions.push_back(i);
  }
  return positions;
}

// Applies `mutations` deterministic single-byte changes, one at a time to a fresh copy of `original`,
// and returns how many the reader accepted. Anything thrown that is not a voxnorm::Error fails.
template <typename ReadAndCheck>
int mutate_and_read(const Bytes& original, const std::vector<std::size_t>& favoured, int mutations,
                    std::uint32_t seed, ReadAndCheck&& read_and_check) {
  std::mt19937 rng(seed);
  int accepted = 0;
  for (int m = 0; m < mutations; ++m) {
    Bytes bytes = original;
    const std::size_t pos = (m % 2 == 0) ? rng() % bytes.size() : favoured[rng() % favoured.size()];
    bytes[pos] = static_cast<std::uint8_t>(bytes[pos] + 1 + rng() % 255);  // always a different value
    try {
      read_and_check(bytes);
      ++accepted;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), Error::Kind::invalid_input) << e.what();
      EXPECT_TRUE(contains(e.what(), "mutant"));
    } catch (const std::exception& e) {
      ADD_FAILURE() << "mutation " << m << " (byte " << pos << "): unexpected " << typeid(e).name() << ": "
                    << e.what();
    }
  }
  return accepted;
}

TEST(Corruption, RandomVxlByteChanges) {
  const Bytes original = write_vxl(two_section_model());
  const int accepted =
      mutate_and_read(original, structural_positions(original), 2000, 1234567u, [](const Bytes& bytes) {
        Model model;
        {
          AllocationBudget budget(read_budget);
          model = read_vxl(bytes, "mutant.vxl");
        }
        expect_vxl_writer_fixed_point(model);
      });
  // Palette, voxel colour and tailer float bytes are free to change, so many mutants must be accepted.
  EXPECT_GT(accepted, 0);
  EXPECT_LT(accepted, 2000);
}

TEST(Corruption, RandomHvaByteChanges) {
  const Bytes original = write_hva(small_animation());
  std::vector<std::size_t> header_positions(24);
  for (std::size_t i = 0; i < header_positions.size(); ++i) header_positions[i] = i;
  const int accepted = mutate_and_read(original, header_positions, 2000, 7654321u, [](const Bytes& bytes) {
    Animation animation;
    {
      AllocationBudget budget(read_budget);
      animation = read_hva(bytes, "mutant.hva");
    }
    expect_hva_writer_fixed_point(animation);
  });
  EXPECT_GT(accepted, 0);
  EXPECT_LT(accepted, 2000);
}

// ---- lenient cases ------------------------------------------------------------------------------

TEST(Lenient, DupByteDifferentFromCountWarns) {
  const Model model = two_section_model();
  const Bytes original = write_vxl(model);
  Bytes bytes = original;
  const SectionLayout s = section_layout(bytes, 0);
  const std::size_t run = column_begin(bytes, s, 1);
  const std::size_t dup = run + 2 + 2 * bytes[run + 1];
  ASSERT_EQ(bytes[dup], bytes[run + 1]);
  bytes[dup] = 77;
  std::vector<Warning> warnings;
  const Model read = read_vxl(bytes, "dup.vxl", &warnings);
  EXPECT_TRUE(same_voxels(read, model));
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0].section, 0u);
  EXPECT_EQ(warnings[0].offset, std::uint64_t{dup});
  EXPECT_TRUE(contains(warnings[0].message, "repeated voxel count"));
  EXPECT_TRUE(write_vxl(read) == original) << "dup is written back as the count";
}

TEST(Lenient, TrailingBytesKeptAndWrittenBack) {
  const Bytes original = write_vxl(two_section_model());
  Bytes bytes = original;
  const Bytes extra = {0xDE, 0xAD, 0xBE, 0xEF, 0x00, 0x01};
  bytes.insert(bytes.end(), extra.begin(), extra.end());
  std::vector<Warning> warnings;
  const Model read = read_vxl(bytes, "trailing.vxl", &warnings);
  EXPECT_EQ(read.trailing_bytes, extra);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0].section, std::nullopt);
  EXPECT_EQ(warnings[0].offset, std::uint64_t{original.size()});
  EXPECT_TRUE(write_vxl(read) == bytes);
}

TEST(Lenient, OutOfTableNormalsKeptAsIs) {
  Model model = two_section_model();
  model.sections[0].normal_type = 4;  // RA2: 244 is the game's extra entry, 255 its "ambient" index
  model.sections[0].grid.set(1, 0, 0, Voxel{5, 244});
  model.sections[0].grid.set(2, 0, 0, Voxel{6, 255});
  model.sections[1].normal_type = 2;  // TS: anything from 36 on is past the table
  model.sections[1].grid.set(1, 0, 1, Voxel{7, 36});
  model.sections[1].grid.set(2, 0, 0, Voxel{8, 255});
  const Bytes bytes = write_vxl(model);
  std::vector<Warning> warnings;
  const Model read = read_vxl(bytes, "normals.vxl", &warnings);
  EXPECT_EQ(read.sections[0].grid.at(1, 0, 0), (Voxel{5, 244}));
  EXPECT_EQ(read.sections[0].grid.at(2, 0, 0), (Voxel{6, 255}));
  EXPECT_EQ(read.sections[1].grid.at(1, 0, 1), (Voxel{7, 36}));
  EXPECT_EQ(read.sections[1].grid.at(2, 0, 0), (Voxel{8, 255}));
  EXPECT_TRUE(same_voxels(read, model));
  EXPECT_TRUE(write_vxl(read) == bytes);
}

TEST(Lenient, NameGarbageAfterNulKeptRaw) {
  Model model = two_section_model();
  // As in yaggun.vxl: "DUMMY03\0" followed by leftovers of an older name.
  const std::array<std::uint8_t, 16> raw = {'D', 'U', 'M', 'M', 'Y', '0', '3', 0, 2, 0, 2, 0, 4, 1, 8, 0};
  model.sections[1].raw_name = raw;
  // And a full 16-character name with no NUL at all.
  std::memcpy(model.sections[0].raw_name.data(), "ABCDEFGHIJKLMNOP", 16);
  const Bytes bytes = write_vxl(model);
  std::vector<Warning> warnings;
  const Model read = read_vxl(bytes, "names.vxl", &warnings);
  EXPECT_EQ(read.sections[1].raw_name, raw);
  EXPECT_EQ(read.sections[1].name(), "DUMMY03");
  EXPECT_EQ(read.sections[0].name(), "ABCDEFGHIJKLMNOP");
  EXPECT_TRUE(warnings.empty());
  EXPECT_TRUE(write_vxl(read) == bytes);
}

TEST(Lenient, HvaNamesWithoutNulKeptRaw) {
  Animation animation = small_animation();
  std::memcpy(animation.raw_name.data(), "OS_HVA_BUILDER  ", 16);
  animation.raw_section_names[1] = {'D', 'U', 'M', 'M', 'Y', '0', '1', 0, 0xFF, 'x', 0, 0, 1, 2, 3, 4};
  const Bytes bytes = write_hva(animation);
  const Animation read = read_hva(bytes, "names.hva");
  EXPECT_EQ(read.raw_name, animation.raw_name);
  EXPECT_EQ(read.raw_section_names, animation.raw_section_names);
  EXPECT_TRUE(write_hva(read) == bytes);
}

TEST(Lenient, HalfEmptyColumnWarnsAndReadsEmpty) {
  Model model = two_section_model();
  Bytes bytes = write_vxl(model);
  const SectionLayout s = section_layout(bytes, 1);
  put_i32(bytes, s.start_entry(1), -1);  // span_end of column (1, 0) stays valid
  std::vector<Warning> warnings;
  const Model read = read_vxl(bytes, "half-empty.vxl", &warnings);
  for (int z = 0; z < s.zs; ++z) model.sections[1].grid.clear(1, 0, z);
  EXPECT_TRUE(same_voxels(read, model));
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0].section, 1u);
  EXPECT_EQ(warnings[0].offset, std::uint64_t{s.start_entry(1)});
}

TEST(Lenient, UnknownNormalTypeWarns) {
  Bytes bytes = write_vxl(two_section_model());
  const std::size_t t = layout_of(bytes).tailer(1);
  bytes[t + 91] = 7;
  std::vector<Warning> warnings;
  const Model read = read_vxl(bytes, "normal-type.vxl", &warnings);
  EXPECT_EQ(read.sections[1].normal_type, 7);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0].section, 1u);
  EXPECT_EQ(warnings[0].offset, std::uint64_t{t + 91});
  EXPECT_TRUE(write_vxl(read) == bytes);
}

TEST(Lenient, HvaWithoutFramesWarns) {
  const Animation animation = small_animation(0, 2);
  const Bytes bytes = write_hva(animation);
  ASSERT_EQ(bytes.size(), 24u + 16 * 2);
  std::vector<Warning> warnings;
  const Animation read = read_hva(bytes, "no-frames.hva", &warnings);
  EXPECT_EQ(read.frame_count, 0u);
  EXPECT_EQ(read.section_count(), 2u);
  EXPECT_TRUE(read.matrices.empty());
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_EQ(warnings[0].offset, std::uint64_t{16});
  EXPECT_TRUE(write_hva(read) == bytes);
}

}  // namespace
}  // namespace voxnorm
