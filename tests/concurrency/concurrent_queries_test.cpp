// Concurrent use of the library the way a user would do it: one tree built once, queried from
// many std::threads and TBB tasks at once (Tracer promises concurrent calls are fine), AO runs
// sharing a tree, imports on several threads, and atomic writes from several threads. Every
// answer must equal the single-threaded one; under ThreadSanitizer (`tsan` preset) any data race
// fails the test.
#include "support/run.hpp"

#include <quadvis/ao.hpp>
#include <quadvis/bvh.hpp>
#include <quadvis/csv.hpp>
#include <quadvis/io.hpp>
#include <quadvis/los.hpp>
#include <quadvis/scenes.hpp>

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <fstream>
#include <random>
#include <thread>
#include <vector>

namespace quadvis {
namespace {

#if defined(__SANITIZE_THREAD__)
// ThreadSanitizer cannot see TBB's own synchronisation (Debian's libtbb is not instrumented), so
// what TBB's worker threads write (a tree built in parallel, AO results) and others read after the
// parallel_for would be reported as races in quadvis's code. Under TSan, TBB is therefore kept to
// the threads that call it (no workers): the concurrency under test comes from the std::threads,
// whose start and join TSan sees, and every report is a real one.
const tbb::global_control g_no_tbb_workers(tbb::global_control::max_allowed_parallelism, 1);
#endif

constexpr int kThreads = 8;

std::vector<Ray> random_rays(const Mesh& mesh, std::size_t n, unsigned seed) {
  const Aabb box = bounds(mesh);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f), d(-1.0f, 1.0f);
  std::vector<Ray> rays(n);
  for (Ray& r : rays) {
    const Vec3f e = box.hi - box.lo;
    r.origin = box.lo + Vec3f{e.x * u(rng), e.y * u(rng), e.z * u(rng)};
    r.dir = {d(rng), d(rng), d(rng)};
    if (u(rng) < 0.5f) r.tfar = 0.3f * length(e);
  }
  return rays;
}

/// Each of kThreads threads answers every ray, half of them one ray at a time, and must give the
/// single-threaded answers.
void expect_concurrent_queries_agree(const Tracer& tracer, const std::vector<Ray>& rays) {
  std::vector<std::uint8_t> ref_occluded(rays.size());
  std::vector<Hit> ref_hits(rays.size());
  tracer.occluded(rays, ref_occluded);
  tracer.intersect(rays, ref_hits);
  std::vector<int> mismatches(kThreads, 0);
  std::vector<std::thread> threads;
  for (int k = 0; k < kThreads; ++k)
    threads.emplace_back([&, k] {
      std::vector<std::uint8_t> occluded(rays.size());
      std::vector<Hit> hits(rays.size());
      if (k % 2 == 0) {
        tracer.occluded(rays, occluded);
        tracer.intersect(rays, hits);
      } else {
        for (std::size_t i = 0; i < rays.size(); ++i) {
          occluded[i] = tracer.occluded(rays[i]) ? 1 : 0;
          hits[i] = tracer.intersect(rays[i]);
        }
      }
      for (std::size_t i = 0; i < rays.size(); ++i)
        if (occluded[i] != ref_occluded[i] || hits[i].triangle != ref_hits[i].triangle || hits[i].t != ref_hits[i].t)
          ++mismatches[k];
    });
  for (std::thread& t : threads) t.join();
  for (int k = 0; k < kThreads; ++k) EXPECT_EQ(mismatches[k], 0) << tracer.name() << ", thread " << k;

  // TBB tasks over slices of one batch.
  std::vector<std::uint8_t> occluded(rays.size());
  std::vector<Hit> hits(rays.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rays.size(), 97), [&](const tbb::blocked_range<std::size_t>& r) {
    const std::span<const Ray> slice(rays.data() + r.begin(), r.size());
    tracer.occluded(slice, std::span<std::uint8_t>(occluded.data() + r.begin(), r.size()));
    tracer.intersect(slice, std::span<Hit>(hits.data() + r.begin(), r.size()));
  });
  EXPECT_EQ(occluded, ref_occluded) << tracer.name();
  std::size_t differ = 0;
  for (std::size_t i = 0; i < rays.size(); ++i) differ += hits[i].triangle != ref_hits[i].triangle || hits[i].t != ref_hits[i].t;
  EXPECT_EQ(differ, 0u) << tracer.name();
}

TEST(Concurrency, ManyThreadsQueryingOneSharedQbvhGetTheSingleThreadedAnswers) {
  const Mesh mesh = scenes::city_block(3, 10.0f, 16);
  const auto tracer = Qbvh::build(mesh);
  expect_concurrent_queries_agree(*tracer, random_rays(mesh, 4000, 1));
}

TEST(Concurrency, ManyThreadsQueryingOneSharedBvh2GetTheSingleThreadedAnswers) {
  const Mesh mesh = scenes::city_block(3, 10.0f, 16);
  const auto tracer = Bvh2::build(mesh);
  expect_concurrent_queries_agree(*tracer, random_rays(mesh, 4000, 2));
}

TEST(Concurrency, TreesBuiltOnSeveralThreadsAtOnceAreTheSame) {
  const Mesh mesh = scenes::torus(1.0f, 0.25f, 48, 24);
  const std::vector<Ray> rays = random_rays(mesh, 2000, 3);
  std::vector<std::vector<Hit>> hits(4, std::vector<Hit>(rays.size()));
  std::vector<std::thread> threads;
  for (int k = 0; k < 4; ++k)
    threads.emplace_back([&, k] {
      const auto tracer = Qbvh::build(mesh);
      tracer->intersect(rays, hits[std::size_t(k)]);
    });
  for (std::thread& t : threads) t.join();
  for (int k = 1; k < 4; ++k)
    for (std::size_t i = 0; i < rays.size(); ++i) {
      ASSERT_EQ(hits[std::size_t(k)][i].triangle, hits[0][i].triangle) << "ray " << i;
      ASSERT_EQ(hits[std::size_t(k)][i].t, hits[0][i].t) << "ray " << i;
    }
}

TEST(Concurrency, AoAndLineOfSightRunConcurrentlyOnOneTreeWithTheSameResults) {
  const Mesh mesh = scenes::well(1.0f, 1.0f, 32);
  const auto tracer = Qbvh::build(mesh);
  AoOptions opt;
  opt.samples = 32;
  opt.bent_normals = true;
  const AoResult ref = ambient_occlusion(*tracer, mesh, opt);
  std::vector<Segment> segments;
  for (const Ray& r : random_rays(mesh, 2000, 4)) segments.push_back({r.origin, r.origin + r.dir});
  const LosResult ref_los = line_of_sight(*tracer, mesh, segments, {});
  std::vector<AoResult> ao(3);
  std::vector<LosResult> los(3);
  std::vector<std::thread> threads;
  for (std::size_t k = 0; k < 3; ++k) {
    threads.emplace_back([&, k] { ao[k] = ambient_occlusion(*tracer, mesh, opt); });
    threads.emplace_back([&, k] { los[k] = line_of_sight(*tracer, mesh, segments, {}); });
  }
  for (std::thread& t : threads) t.join();
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(ao[k].ao, ref.ao);
    EXPECT_EQ(ao[k].bent_normals, ref.bent_normals);
    ASSERT_EQ(los[k].answers.size(), ref_los.answers.size());
    for (std::size_t i = 0; i < segments.size(); ++i) {
      ASSERT_EQ(los[k].answers[i].visible, ref_los.answers[i].visible) << "segment " << i;
      ASSERT_EQ(los[k].answers[i].triangle, ref_los.answers[i].triangle) << "segment " << i;
    }
  }
}

TEST(Concurrency, MeshesReadOnSeveralThreadsAtOnceAreIdentical) {
  const auto file = test::data_file("torus.off");
  const Mesh ref = io::read_mesh(file);
  std::vector<Mesh> meshes(4);
  std::vector<std::thread> threads;
  for (std::size_t k = 0; k < meshes.size(); ++k) threads.emplace_back([&, k] { meshes[k] = io::read_mesh(file); });
  for (std::thread& t : threads) t.join();
  for (const Mesh& m : meshes) {
    EXPECT_EQ(m.positions, ref.positions);
    EXPECT_EQ(m.polygon_indices, ref.polygon_indices);
    EXPECT_EQ(m.diagnostics.halfedge_rejected_faces, ref.diagnostics.halfedge_rejected_faces);
  }
}

TEST(Concurrency, AtomicWritesFromManyThreadsEachLandWholeAndLeaveNoTemporary) {
  test::TempDir dir;
  std::vector<std::thread> threads;
  for (int k = 0; k < kThreads; ++k)
    threads.emplace_back([&, k] {
      for (int round = 0; round < 20; ++round)
        io::write_csv(dir / ("out" + std::to_string(k) + ".csv"), [&](io::CsvWriter& w) {
          w.integer(k).integer(round).end_row();
        });
    });
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(dir.files().size(), std::size_t(kThreads));
  for (int k = 0; k < kThreads; ++k)
    EXPECT_EQ(test::read_file(dir / ("out" + std::to_string(k) + ".csv")), std::to_string(k) + ",19\n");
  EXPECT_EQ(io::temporary_files_being_written(), 0u);
}

}  // namespace
}  // namespace quadvis
