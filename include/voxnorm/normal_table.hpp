// The fixed normal tables of the games (Tiberian Sun: 36 directions, Red Alert 2: 244 public
// entries + the game's index 244 = entry 240) and the snapping of a direction to a table index.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>

namespace voxnorm {

using Vec3 = std::array<double, 3>;

class NormalTable {
 public:
  // Table for a tailer normal-type byte: 2 = TS, 4 = RA2; nullptr for any other value.
  static const NormalTable* for_type(std::uint8_t normal_type);
  static const NormalTable& tiberian_sun();
  static const NormalTable& red_alert_2();

  std::uint8_t type() const { return type_; }
  const char* name() const { return name_; }
  // Entries a writer may emit (36 or 244).
  std::size_t size() const { return entries_.size(); }
  std::span<const Vec3> entries() const { return entries_; }

  // The direction an index stands for, or nullopt when the game has none (out of range).
  // RA2 index 244 exists in the game and equals entry 240 (vxl-format.md §4.3).
  std::optional<Vec3> direction(std::uint8_t index) const;
  bool valid(std::uint8_t index) const { return direction(index).has_value(); }

  // The entry closest to `direction` (largest dot product; ties go to the lowest index, so RA2
  // 240..243 always snap to 240). `direction` need not be unit length; zero gives index 0.
  std::uint8_t nearest(const Vec3& direction) const;
  // The same by comparing every entry (nearest() compares only the entries that can win).
  std::uint8_t nearest_by_full_scan(const Vec3& direction) const;

 private:
  NormalTable(std::uint8_t type, const char* name, std::span<const Vec3> entries, int alias_index,
              int alias_of)
      : type_(type), name_(name), entries_(entries), alias_index_(alias_index), alias_of_(alias_of) {}
  std::uint8_t type_;
  const char* name_;
  std::span<const Vec3> entries_;
  int alias_index_;  // an index past the table that the game still understands (-1: none)
  int alias_of_;
};

}  // namespace voxnorm
