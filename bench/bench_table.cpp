// bench_table [--out docs/performance.md] [--cli build/apps/voxnorm/voxnorm] [--quick] [--only TEXT]:
// runs every case (with --only, those whose "model method" contains TEXT, e.g. "ta_omcv default"
// or "sphere"; no page is written then) in its own process (so that peak memory is the case's
// own), prints one table and writes the performance page. Times are medians of repeated runs on this (shared,
// noisy) machine; the ratios that the targets talk about are measured in the same run, pairs interleaved.
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <thread>
#include <vector>

#include "bench_cases.hpp"
#include "voxnorm/normals.hpp"

namespace voxnorm::bench {
namespace {

using Clock = std::chrono::steady_clock;

struct Result {
  bool ok = false;
  bool timed_out = false;
  double ms = 0;           // median
  double best_ms = 0;      // fastest run (the least disturbed by the rest of the machine)
  double peak_mb = 0;      // peak resident memory of the process running the case
  std::size_t voxels = 0;  // surface voxels
};

// A case: `prepare` (untimed) before every timed `run` (which returns surface voxels).
struct Case {
  std::function<void()> prepare;
  std::function<std::size_t()> run;
};

// Waits for the child; false (and the child killed) when it takes longer than `timeout_s`.
bool wait_for_child(pid_t pid, double timeout_s) {
  const auto start = Clock::now();
  int status = 0;
  while (waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::duration<double>(Clock::now() - start).count() > timeout_s) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      return false;
    }
    usleep(2000);
  }
  return true;
}

// Runs the case `repeats` times in a child process.
Result in_child(const Case& work, int repeats, double timeout_s) {
  int fd[2];
  if (pipe(fd) != 0) return {};
  const pid_t pid = fork();
  if (pid == 0) {
    close(fd[0]);
    std::vector<double> times;
    std::size_t voxels = 0;
    work.prepare();
    voxels = work.run();  // warm-up (page faults, caches)
    for (int i = 0; i < repeats; ++i) {
      work.prepare();
      const auto t0 = Clock::now();
      voxels = work.run();
      times.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
    std::sort(times.begin(), times.end());
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    const double out[4] = {times[times.size() / 2], usage.ru_maxrss / 1024.0, static_cast<double>(voxels),
                           times.front()};
    if (write(fd[1], out, sizeof out) != sizeof out) _exit(2);
    _exit(0);
  }
  close(fd[1]);
  Result r;
  if (!wait_for_child(pid, timeout_s)) {
    r.timed_out = true;
    close(fd[0]);
    return r;
  }
  double in[4];
  if (read(fd[0], in, sizeof in) == sizeof in) {
    r.ok = true;
    r.ms = in[0];
    r.best_ms = in[3];
    r.peak_mb = in[1];
    r.voxels = static_cast<std::size_t>(in[2]);
  }
  close(fd[0]);
  return r;
}

// Two cases timed in turn in one child process (which of the two goes first alternates), `pairs`
// times after a warm-up of each: the median of the per-pair ratios B ÷ A, so that a slow spell
// of this shared machine weighs on both sides of a ratio. Negative when it failed or timed out.
double paired_ratio(const Case& a, const Case& b, int pairs, double timeout_s) {
  int fd[2];
  if (pipe(fd) != 0) return -1;
  const pid_t pid = fork();
  if (pid == 0) {
    close(fd[0]);
    auto timed = [](const Case& c) {
      c.prepare();
      const auto t0 = Clock::now();
      c.run();
      return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    };
    timed(a), timed(b);  // warm-up
    std::vector<double> ratios;
    for (int i = 0; i < pairs; ++i) {
      double ta, tb;
      if (i % 2 == 0) {
        ta = timed(a), tb = timed(b);
      } else {
        tb = timed(b), ta = timed(a);
      }
      ratios.push_back(tb / ta);
    }
    std::sort(ratios.begin(), ratios.end());
    const double out = ratios[ratios.size() / 2];
    if (write(fd[1], &out, sizeof out) != sizeof out) _exit(2);
    _exit(0);
  }
  close(fd[1]);
  if (!wait_for_child(pid, timeout_s)) {
    close(fd[0]);
    return -1;
  }
  double ratio = -1;
  if (read(fd[0], &ratio, sizeof ratio) != sizeof ratio) ratio = -1;
  close(fd[0]);
  return ratio;
}

// Recomputes every section of a fresh copy of `model`; the copy is made before the clock starts
// (for the 10^6 sphere it is 0.5 GB, about a second of page faults here, and not computing).
Case compute(const Model& model, NormalMethod method, double radius, unsigned threads) {
  NormalOptions options;
  options.method = method;
  options.radius = radius;
  options.threads = threads;
  auto copy = std::make_shared<Model>();
  return {[copy, &model] { *copy = model; },
          [copy, options] {
            std::size_t surface = 0;
            for (Section& s : copy->sections) {
              const NormalTable* table = NormalTable::for_type(s.normal_type);
              surface +=
                  recompute_section_normals(s, table ? *table : NormalTable::red_alert_2(), options, false)
                      .surface_voxels;
            }
            return surface;
          }};
}

// The machine's own scaling, to read the 2-thread ratio against: a chain of multiply-adds (no
// memory traffic, nothing serial) about as long as the normals of a Kirov-size model on one
// thread (some 12 ms here), on the calling thread alone or in halves with one std::thread (whose
// start, some 50 µs, counts). With two free cores it gives 0.50; on this shared machine a
// stand-alone run of the same loop measured 0.50–0.58 (session 11): what a ratio shows above
// 0.50 is partly the machine's, up to this row.
Case arithmetic(unsigned threads) {
  return {[] {},
          [threads] {
            constexpr std::uint64_t steps = 7'000'000;
            auto chain = [](std::uint64_t n) {
              double x = 1;
              for (std::uint64_t i = 0; i < n; ++i) x = x * 1.0000001 + 1e-9;
              return x;
            };
            double a = 0, b = 0;
            if (threads <= 1) {
              a = chain(steps);
            } else {
              std::thread helper([&] { b = chain(steps / 2); });
              a = chain(steps - steps / 2);
              helper.join();
            }
            return static_cast<std::size_t>(a + b > 0);  // keeps the loops
          }};
}

// The same with the processor's arithmetic units kept busy: twelve independent chains of 4-wide
// vectors (GCC vector extensions, two SSE2 operations each on the baseline build), so that each
// thread issues multiplies and adds as fast as the core can take them, as the normals' inner
// loops do. The chain above only waits on its own latency, which leaves the core's units idle
// for whatever shares them: where the two virtual cores share physical cores with other work
// (session 14, stand-alone runs of this loop: 0.50–0.59 while the chain gave 0.50–0.53; similar
// loops of AVX vectors 0.49–0.77), this row shows what 2 threads can gain on such work at that
// moment.
Case vector_arithmetic(unsigned threads) {
  return {[] {},
          [threads] {
            constexpr std::uint64_t steps = 700'000;  // about as long as the chain
            typedef double Vector __attribute__((vector_size(32)));
            auto chains = [](std::uint64_t n) {
              static volatile double factor = 1.0000001;  // not known to the compiler
              const double f = factor;
              const Vector m = {f, f, f, f}, c = {1e-9, 1e-9, 1e-9, 1e-9};
              Vector v[12];
              for (int k = 0; k < 12; ++k) v[k] = Vector{1, 2, 3, 4} + k;
              for (std::uint64_t i = 0; i < n; ++i)
                for (auto& x : v) x = x * m + c;
              double sum = 0;
              for (const auto& x : v) sum += x[0] + x[1] + x[2] + x[3];
              return sum;
            };
            double a = 0, b = 0;
            if (threads <= 1) {
              a = chains(steps);
            } else {
              std::thread helper([&] { b = chains(steps / 2); });
              a = chains(steps - steps / 2);
              helper.join();
            }
            return static_cast<std::size_t>(a + b > 0);  // keeps the loops
          }};
}

// The wall time of one run of a program (started directly, not through a shell, whose own
// start-up would count on both sides of a ratio), its output sent to /dev/null; −1 when it
// could not run or failed.
double run_program_ms(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  const auto t0 = Clock::now();
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) return -1;
  int status = 0;
  if (waitpid(pid, &status, 0) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) return -1;
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

}  // namespace
}  // namespace voxnorm::bench

int main(int argc, char** argv) {
  using namespace voxnorm;
  using namespace voxnorm::bench;
  std::string out_path, cli = "build/apps/voxnorm/voxnorm";
  bool quick = false;
  std::string only;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--out") && i + 1 < argc)
      out_path = argv[++i];
    else if (!std::strcmp(argv[i], "--cli") && i + 1 < argc)
      cli = argv[++i];
    else if (!std::strcmp(argv[i], "--quick"))
      quick = true;
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc)
      only = argv[++i];
    else {
      std::fprintf(stderr, "usage: bench_table [--out FILE.md] [--cli PATH] [--quick] [--only TEXT]\n");
      return 1;
    }
  }
  if (!only.empty() && !out_path.empty()) {
    std::fprintf(stderr, "bench_table: --only runs part of the table; it does not write --out\n");
    return 1;
  }
  auto wanted = [&](const std::string& model, const std::string& method) {
    return only.empty() || (model + " " + method).find(only) != std::string::npos;
  };
  const int repeats = quick ? 3 : 7;
  const double timeout = quick ? 10 : 60;
  std::ostringstream md;
  md << "# Performance\n\nGenerated by `scripts/bench.sh` (which runs `build/bench/bench_table --out "
        "docs/performance.md`) on "
        "this 2-core machine; rerun it to refresh this page. Every case runs in its own process: *ms* is the "
        "median of "
     << repeats
     << " runs after a warm-up and *best ms* the fastest of them (on this shared machine the median moves "
        "with what else runs; the fastest is the steadier measure of the code), *peak MB* the process's peak "
        "resident memory. Compute only: surface "
        "analysis, estimation and snapping of every section (no file I/O). Cases over "
     << timeout << " s are stopped and shown as such.\n\n";
  md << "| model | method | radius | threads | surface voxels | ms | best ms | voxels/s | peak MB "
        "|\n|---|---|---|---|---|---|---|---|---|\n";
  std::printf("%-16s %-10s %7s %7s %9s %10s %10s %12s %8s\n", "model", "method", "radius", "threads",
              "voxels", "ms", "best ms", "voxels/s", "peak MB");
  struct Row {
    std::string model, method;
    double radius;
    unsigned threads;
    Result r;
  };
  std::vector<Row> rows;
  auto report = [&](const Row& row) {
    const Result& r = row.r;
    const std::string ms = r.timed_out ? "> " + fmt("%.0f", timeout * 1000)
                           : r.ok      ? fmt("%.2f", r.ms)
                                       : "failed";
    const std::string best = r.ok ? fmt("%.2f", r.best_ms) : "-";
    const std::string rate = r.ok && r.ms > 0 ? fmt("%.3g", r.voxels / (r.ms / 1000)) : "-";
    std::printf("%-16s %-10s %7.2f %7u %9zu %10s %10s %12s %8.1f\n", row.model.c_str(), row.method.c_str(),
                row.radius, row.threads, r.voxels, ms.c_str(), best.c_str(), rate.c_str(), r.peak_mb);
    std::fflush(stdout);
    md << "| " << row.model << " | " << row.method << " | " << row.radius << " | " << row.threads << " | "
       << r.voxels << " | " << ms << " | " << best << " | " << rate << " | "
       << (r.ok ? fmt("%.1f", r.peak_mb) : "-") << " |\n";
    rows.push_back(row);
  };
  auto find = [&](const std::string& model, const std::string& method, double radius,
                  unsigned threads) -> const Result* {
    for (const Row& row : rows)
      if (row.model == model && row.method == method && row.radius == radius && row.threads == threads)
        return &row.r;
    return nullptr;
  };

  const std::vector<double> radii = {1.7, 3.54, 5, 10, 25, 50, 100};
  std::vector<std::string> models;
  for (const char* stem : {"ta_omcv", "vengi_cc"}) {
    const auto model = load_shared_model(stem);
    if (!model) continue;
    models.push_back(stem);
    for (NormalMethod m : all_normal_methods())
      for (unsigned threads : {1u, 2u})
        if (wanted(stem, normal_method_name(m)))
          report({stem, normal_method_name(m), 3.54, threads,
                  in_child(compute(*model, m, 3.54, threads), repeats, timeout)});
    for (NormalMethod m : all_normal_methods())
      for (double r : radii) {
        if (r == 3.54 || !wanted(stem, normal_method_name(m))) continue;
        report(
            {stem, normal_method_name(m), r, 2, in_child(compute(*model, m, r, 2), quick ? 1 : 3, timeout)});
      }
  }
  // Every method on the spheres too (until session 18 `default` alone), at the default radius.
  for (double surface : {1e3, 1e4, 1e5, 1e6}) {
    const std::string name = "sphere " + fmt("%.0e", surface);
    std::optional<Model> sphere;
    for (NormalMethod m : all_normal_methods()) {
      if (!wanted(name, normal_method_name(m))) continue;
      if (!sphere) sphere = sphere_model(surface);
      for (unsigned threads : {1u, 2u})
        report({name, normal_method_name(m), 3.54, threads,
                in_child(compute(*sphere, m, 3.54, threads), quick ? 1 : 3, timeout)});
    }
  }

  // The target ratios: each measured as interleaved pairs in one process (paired_ratio), the
  // absolute times from the rows above, and whole-process runs.
  md << "\n## Targets\n\nRatios are medians of " << (quick ? 3 : 9)
     << " interleaved pairs timed in one process (the table above has each side's own median).\n\n"
     << "| case | measured | required | aim |\n|---|---|---|---|\n";
  const int pairs = quick ? 3 : 9;
  auto ratio_text = [&](double r) { return r > 0 ? fmt("%.2f", r) : std::string("stopped or failed"); };
  for (const std::string& model : models) {
    const auto loaded = load_shared_model(model);
    if (!loaded) continue;
    for (NormalMethod m : all_normal_methods()) {
      if (!find(model, normal_method_name(m), 100, 2)) continue;
      const double r =
          paired_ratio(compute(*loaded, m, 3.54, 2), compute(*loaded, m, 100, 2), pairs, 4 * timeout);
      md << "| " << model << " " << normal_method_name(m) << ": r = 100 time ÷ r = 3.54 time | "
         << ratio_text(r) << " | ≤ 5 | ≤ 2 |\n";
    }
    const Result* two = find(model, "default", 3.54, 2);
    if (find(model, "default", 3.54, 1) && two) {
      const double r = paired_ratio(compute(*loaded, NormalMethod::best, 3.54, 1),
                                    compute(*loaded, NormalMethod::best, 3.54, 2), pairs, 4 * timeout);
      md << "| " << model << " default: 2 threads ÷ 1 thread | " << ratio_text(r) << " | ≤ 0.6 | ≤ 0.52 |\n";
      const double machine = paired_ratio(arithmetic(1), arithmetic(2), pairs, 4 * timeout);
      md << "| the machine itself, measured right after (arithmetic alone, 2 threads ÷ 1 thread; not a "
            "target) | "
         << ratio_text(machine) << " | | |\n";
      const double busy = paired_ratio(vector_arithmetic(1), vector_arithmetic(2), pairs, 4 * timeout);
      md << "| the machine itself, its arithmetic units busy (independent vector chains alone, 2 threads ÷ "
            "1 thread; not a target) | "
         << ratio_text(busy) << " | | |\n";
    }
    if (two && two->ok)
      md << "| " << model << " default, r = 3.54, 2 threads | " << fmt("%.1f ms", two->ms)
         << fmt(" (best %.1f ms)", two->best_ms) << " | ≤ 20 ms | ≤ 5 ms |\n";
    const Result* paper = find(model, "tangent", 3.54, 2);
    if (paper && paper->ok)
      md << "| " << model << " tangent, r = 3.54, 2 threads | " << fmt("%.1f ms", paper->ms)
         << fmt(" (best %.1f ms)", paper->best_ms) << " | ≤ 100 ms | ≤ 20 ms |\n";
  }
  // A third Kirov-size model with a larger grid (136 × 60 × 68, 35,947 voxels), outside the
  // issue's two: there a ball of 100 does not hold the grid, and the FFT's padded grid is 6 times
  // ta_omcv's. Reported so that the ratios are not read as true of every model.
  if (only.empty())
    if (const auto larger = load_shared_model("rv_zepu")) {
      for (NormalMethod m : all_normal_methods()) {
        const double r = paired_ratio(compute(*larger, m, 3.54, 2), compute(*larger, m, 100, 2),
                                      quick ? 3 : 5, 4 * timeout);
        md << "| rv_zepu (larger grid; not one of the issue's models) " << normal_method_name(m)
           << ": r = 100 time ÷ r = 3.54 time | " << ratio_text(r) << " | ≤ 5 | ≤ 2 |\n";
      }
    }
  const Result* big = find("sphere 1e+06", "default", 3.54, 2);
  if (big)
    md << "| 10⁶ surface voxels, default, 2 threads | "
       << (big->ok ? fmt("%.0f ms", big->ms) : std::string("stopped")) << " (" << big->voxels
       << " voxels) | ≤ 5 s | ≤ 1 s |\n";

  // Whole-process ratios through the CLI, pairs interleaved.
  const auto dir = shared_vxl_dir();
  std::error_code ec;
  if (only.empty() && !models.empty() && std::filesystem::exists(cli, ec)) {
    const std::string tmp = "/tmp/voxnorm-bench-" + std::to_string(getpid());
    std::filesystem::create_directories(tmp);
    const std::string model = (dir / (models[0] + ".vxl")).string();
    // A pair takes some 20 ms, and on this shared machine one run's time can double: more pairs
    // than the compute cases get (41; even so, one build measured 2.88 and 3.35 an hour apart).
    const int process_pairs = quick ? 5 : 41;
    std::vector<double> normals_ms, convert_ms;
    for (int i = 0; i < process_pairs; ++i) {
      normals_ms.push_back(run_program_ms({cli, "normals", model, "-o", tmp + "/n.vxl", "--force"}));
      convert_ms.push_back(run_program_ms({cli, "convert", model, "-o", tmp + "/c.vxl", "--force"}));
    }
    md << "| `voxnorm normals` ÷ `voxnorm convert`, " << models[0] << ", whole process | "
       << fmt("%.2f", median(normals_ms) / median(convert_ms)) << " (" << fmt("%.1f", median(normals_ms))
       << " / " << fmt("%.1f ms", median(convert_ms)) << ", medians of " << process_pairs
       << " interleaved pairs) | ≤ 3 | ≤ 1.5 |\n";
    std::vector<double> all_ms;
    for (int i = 0; i < 3; ++i)
      all_ms.push_back(run_program_ms({cli, "normals", dir.string(), "--out-dir", tmp + "/all", "--force"}));
    md << "| `voxnorm normals` over all shared models, end to end | " << fmt("%.0f ms", median(all_ms))
       << " | ≤ 2 s | ≤ 0.5 s |\n";
    std::filesystem::remove_all(tmp, ec);
  }
  md << "\nThe comparison with Open3D and CGAL follows when scripts/bench.sh could build peers_bench "
        "(it needs libopen3d-dev and libcgal-dev). PCL is not compared.\n";
  std::printf("\n%s", md.str().substr(md.str().find("## Targets")).c_str());
  if (!out_path.empty()) {
    std::ofstream(out_path) << md.str();
    std::printf("\nwrote %s\n", out_path.c_str());
  }
  return 0;
}
