// detail::parallel_for and its thread pool, and the rule that the thread count never changes a
// result (recompute_section_normals gives the same bytes for any count).
#include "common/parallel.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <thread>

#include "test_support.hpp"
#include "voxnorm/normals.hpp"
#include "voxnorm/shapes.hpp"
#include "voxnorm/surface.hpp"

namespace voxnorm {
namespace {

// True when every index of [0, count) was handed to fn exactly once.
bool covers_once(std::size_t count, unsigned threads, std::size_t min_per_thread) {
  std::vector<std::atomic<int>> seen(count);
  std::atomic<bool> bad{false};
  detail::parallel_for(count, threads, min_per_thread, [&](std::size_t begin, std::size_t end) {
    if (begin > end || end > count) bad = true;
    for (std::size_t i = begin; i < end && i < count; ++i) ++seen[i];
  });
  for (const auto& s : seen) bad = bad || s != 1;
  return !bad;
}

TEST(ParallelFor, CoversEveryItemOnce) {
  for (std::size_t count : {0, 1, 2, 7, 100, 1000, 12345})
    for (unsigned threads : {0u, 1u, 2u, 3u, 8u, 100u})
      for (std::size_t min : {0, 1, 16, 1000})
        EXPECT_TRUE(covers_once(count, threads, min)) << count << " " << threads << " " << min;
}

TEST(ParallelFor, ConcurrentAndNestedCallers) {
  // Several callers at once, each nesting a second parallel_for: one gets the pool, the others
  // start their own threads.
  std::atomic<std::size_t> total{0};
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c)
    callers.emplace_back([&] {
      for (int round = 0; round < 50; ++round)
        detail::parallel_for(64, 3, 1, [&](std::size_t begin, std::size_t end) {
          for (std::size_t i = begin; i < end; ++i)
            detail::parallel_for(10, 2, 1, [&](std::size_t b, std::size_t e) { total += e - b; });
        });
    });
  for (auto& t : callers) t.join();
  EXPECT_EQ(total.load(), 4u * 50 * 64 * 10);
}

TEST(ParallelFor, WorksInAForkedChild) {
  ASSERT_TRUE(covers_once(1000, 2, 1));  // the parent's pool exists now
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) _exit(covers_once(1000, 2, 1) && covers_once(5000, 4, 1) ? 0 : 1);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  EXPECT_TRUE(covers_once(1000, 2, 1));
}

// A sphere with a hollow core and stored normals on every voxel, so that every path of
// recompute_section_normals runs: estimation, carried-over directions, a table change.
Section test_section() {
  Section s;
  const double c = 30.4;
  s.grid = digitize(
      [&](const Vec3& p) {
        const double d = std::hypot(p[0] - c, p[1] - c, p[2] - c * 0.8);
        return std::max(d - 26, 9 - d);
      },
      62, 61, 50, [](int, int, int) { return std::uint8_t{3}; });
  for (int z = 0; z < s.grid.nz(); ++z)
    for (int y = 0; y < s.grid.ny(); ++y)
      for (int x = 0; x < s.grid.nx(); ++x)
        if (s.grid.solid(x, y, z))
          s.grid.at(x, y, z).normal = static_cast<std::uint8_t>((x * 7 + y * 3 + z) % 250);
  s.normal_type = 4;
  return s;
}

TEST(ParallelFor, RecomputedNormalsDoNotDependOnTheThreadCount) {
  const Section original = test_section();
  for (const NormalTable* table : {&NormalTable::red_alert_2(), &NormalTable::tiberian_sun()})
    for (NormalMethod method : {NormalMethod::best, NormalMethod::tangent})
      for (bool only_missing : {false, true}) {
        NormalOptions options;
        options.method = method;
        options.threads = 1;
        Section one = original;
        const SectionNormalStats a = recompute_section_normals(one, *table, options, only_missing);
        EXPECT_GT(a.recomputed, 0u);
        for (unsigned threads : {2u, 3u, 0u}) {
          options.threads = threads;
          Section many = original;
          const SectionNormalStats b = recompute_section_normals(many, *table, options, only_missing);
          SCOPED_TRACE(std::string(normal_method_name(method)) + " " + table->name() + " threads " +
                       std::to_string(threads));
          EXPECT_EQ(b.voxels, a.voxels);
          EXPECT_EQ(b.surface_voxels, a.surface_voxels);
          EXPECT_EQ(b.recomputed, a.recomputed);
          EXPECT_EQ(b.changed, a.changed);
          EXPECT_TRUE(many.grid.voxels().cells() == one.grid.voxels().cells());
          EXPECT_EQ(many.normal_type, one.normal_type);
        }
      }
}

// Every method, on every thread count, at radii where a method's cost model weighs one way of
// summing against another: the choice must not depend on the threads (the ways differ in
// rounding). Until session 10 `gaussian` weighed its grid path's cost divided by the threads and
// chose it on two threads but not on one here (found by fuzz_normals: this is its input, a
// 16 × 12 × 16 grid whose first 360 cells take these bits).
TEST(ParallelFor, EveryMethodsNormalsDoNotDependOnTheThreadCount) {
  const unsigned char bits[] = {0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65,
                                0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65,
                                0x65, 0x65, 0x65, 0x65, 0x65, 0x66, 0x65, 0x65, 0x65, 0x65, 0x65, 0x65,
                                0x65, 0x65, 0x65, 0xff, 0x65, 0xaf, 0xff, 0x56, 0x5d};
  VoxelGrid fuzzed(16, 12, 16);
  for (std::size_t bit = 0; bit < 8 * sizeof bits; ++bit)
    if (bits[bit / 8] >> (bit % 8) & 1)
      fuzzed.set(static_cast<int>(bit % 16), static_cast<int>(bit / 16 % 12), static_cast<int>(bit / 192),
                 {1, 0});
  const VoxelGrid ball =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 9.3, p[1] - 8.8, p[2] - 9.1) - 7; }, 19, 18, 19,
               [](int, int, int) { return std::uint8_t{1}; });
  for (const VoxelGrid* grid : {static_cast<const VoxelGrid*>(&fuzzed), static_cast<const VoxelGrid*>(&ball)})
    for (const ShellPolicy shell : {ShellPolicy::face, ShellPolicy::shell26}) {
      const Surface surface(*grid, shell, 1);
      for (const NormalMethod method : all_normal_methods())
        for (const double radius : {3.54, 7.3125, 12.0}) {
          NormalOptions options;
          options.method = method;
          options.radius = radius;
          options.threads = 1;
          const std::vector<Vec3> one = estimate_normals(surface, surface.shell(), options);
          for (const unsigned threads : {2u, 3u}) {
            options.threads = threads;
            EXPECT_TRUE(estimate_normals(surface, surface.shell(), options) == one)
                << normal_method_name(method) << " r " << radius << " threads " << threads;
          }
        }
    }
}

// More threads than a pass has jobs or than the machine has cores give the same normals.
// `tangent`'s FFT pass once kept 9 working arrays for up to 12 jobs, so a 10th thread working at
// the same moment would have found none (16 cores and --threads 0); on this 2-core machine the
// threads rarely overlap that much, so this checks the results rather than reproducing that.
TEST(ParallelFor, ManyThreadsOnTheFftPasses) {
  if (!summation_available(Summation::fft)) GTEST_SKIP() << "built without FFTW";
  const VoxelGrid ball =
      digitize([](const Vec3& p) { return std::hypot(p[0] - 9.3, p[1] - 8.8, p[2] - 9.1) - 7; }, 19, 18, 19,
               [](int, int, int) { return std::uint8_t{1}; });
  const Surface surface(ball, ShellPolicy::shell26, 1);
  for (const NormalMethod method : {NormalMethod::tangent, NormalMethod::cubed, NormalMethod::covariance}) {
    NormalOptions options;
    options.method = method;
    options.radius = 9;
    options.summation = Summation::fft;
    options.threads = 1;
    const std::vector<Vec3> one = estimate_normals(surface, surface.shell(), options);
    options.threads = 16;
    EXPECT_TRUE(estimate_normals(surface, surface.shell(), options) == one) << normal_method_name(method);
  }
}

}  // namespace
}  // namespace voxnorm
