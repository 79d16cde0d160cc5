// Google Benchmark: normal estimation (compute only: surface analysis + estimate + snap) for every
// method, on real models and on scaling spheres, at several radii and thread counts.
//   build/bench/normals_bench --benchmark_filter=default
#include <benchmark/benchmark.h>

#include "bench_cases.hpp"
#include "voxnorm/normals.hpp"

namespace voxnorm::bench {
namespace {

void run_case(benchmark::State& state, const Model& model, NormalMethod method, double radius,
              unsigned threads) {
  NormalOptions options;
  options.method = method;
  options.radius = radius;
  options.threads = threads;
  std::size_t surface = 0;
  for (auto _ : state) {
    state.PauseTiming();  // the copy (0.5 GB for the largest sphere) is not computing
    Model copy = model;
    state.ResumeTiming();
    surface = 0;
    for (Section& s : copy.sections) {
      const NormalTable* table = NormalTable::for_type(s.normal_type);
      surface += recompute_section_normals(s, table ? *table : NormalTable::red_alert_2(), options, false)
                     .surface_voxels;
    }
    benchmark::DoNotOptimize(copy);
    state.PauseTiming();
    copy = Model{};
    state.ResumeTiming();
  }
  state.counters["surface_voxels"] = static_cast<double>(surface);
  state.counters["voxels_per_second"] =
      benchmark::Counter(static_cast<double>(surface), benchmark::Counter::kIsIterationInvariantRate);
}

void register_all() {
  const double radii[] = {1.7, 3.54, 5, 10, 25, 50, 100};
  for (const char* stem : {"ta_omcv", "vengi_cc"}) {
    auto model = load_shared_model(stem);
    if (!model) continue;  // shared data absent: these cases are not registered
    auto shared = std::make_shared<Model>(std::move(*model));
    for (NormalMethod method : all_normal_methods())
      for (double r : radii)
        for (unsigned threads : {1u, 2u}) {
          const std::string name = std::string(stem) + "/" + normal_method_name(method) + "/r" +
                                   std::to_string(r).substr(0, 4) + "/threads:" + std::to_string(threads);
          benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& st) {
            run_case(st, *shared, method, r, threads);
          })->Unit(benchmark::kMillisecond);
        }
  }
  for (double surface : {1e3, 1e4, 1e5, 1e6}) {
    auto model = std::make_shared<Model>(sphere_model(surface));
    for (NormalMethod method : all_normal_methods())
      for (unsigned threads : {1u, 2u}) {
        const std::string name = "sphere" + std::to_string(static_cast<long>(surface)) + "/" +
                                 normal_method_name(method) + "/r3.54/threads:" + std::to_string(threads);
        benchmark::RegisterBenchmark(name.c_str(), [=](benchmark::State& st) {
          run_case(st, *model, method, 3.54, threads);
        })->Unit(benchmark::kMillisecond);
      }
  }
}

}  // namespace
}  // namespace voxnorm::bench

int main(int argc, char** argv) {
  voxnorm::bench::register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
