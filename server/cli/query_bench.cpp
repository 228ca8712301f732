// `okrobot bench query`: query accuracy on the task queries of synthetic homes (top-1 is the
// intended object; ambiguous queries must say so), not_found on labels the home lacks, and
// latency on a 200k-voxel 512-d map next to a naive scalar loop in the same run.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>
#include <set>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/query/query.h"
#include "engine/query/similarity.h"
#include "engine/sim/scene_generator.h"
#include "engine/sim/tasks.h"
#include "server/cli/bench.h"
#include "server/cli/bench_homes.h"

namespace okrobot::cli {

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

bool candidateIs(const query::Candidate& c, const BenchHome& h, const Eigen::Isometry3d& T_world_map,
                 const std::vector<std::uint16_t>& ids) {
  const Eigen::Vector3d p = T_world_map * c.center.cast<double>();
  for (std::uint16_t id : ids) {
    const sim::Object* o = h.scene.find(id);
    if (!o) continue;
    sim::Aabb box = sim::objectBounds(*o);
    const Eigen::Vector3d pad = Eigen::Vector3d::Constant(0.10);
    if ((p.array() >= (box.min - pad).array()).all() && (p.array() <= (box.max + pad).array()).all()) return true;
  }
  return false;
}

/// What a candidate is in truth: the label and id of the smallest object whose box (padded by
/// 10 cm) holds its centre, or "nothing".
std::string truthAt(const query::Candidate& c, const BenchHome& h, const Eigen::Isometry3d& T_world_map) {
  const Eigen::Vector3d p = T_world_map * c.center.cast<double>();
  const sim::Object* best = nullptr;
  double best_volume = 1e30;
  for (const auto& o : h.scene.objects) {
    if (o.kind == sim::ObjectKind::structure) continue;
    const sim::Aabb box = sim::objectBounds(o);
    const Eigen::Vector3d pad = Eigen::Vector3d::Constant(0.10);
    if (!((p.array() >= (box.min - pad).array()).all() && (p.array() <= (box.max + pad).array()).all())) continue;
    const double volume = (box.max - box.min).prod();
    if (volume < best_volume) {
      best_volume = volume;
      best = &o;
    }
  }
  return best ? best->label + "#" + std::to_string(best->id) : "nothing";
}

/// The first candidates of an answer, for the failure list: what they are in truth and why they ranked.
json describeCandidates(const query::QueryResult& r, const BenchHome& h, const Eigen::Isometry3d& T_world_map) {
  json out = json::array();
  for (std::size_t i = 0; i < r.candidates.size() && i < 6; ++i) {
    const auto& c = r.candidates[i];
    out.push_back({{"truth", truthAt(c, h, T_world_map)},
                   {"score", std::round(c.score * 1000) / 1000},
                   {"similarity", std::round(c.similarity * 1000) / 1000},
                   {"support", std::round(c.support * 1000) / 1000},
                   {"voxels", c.voxels},
                   {"points", c.points},
                   {"color_match", std::round(c.color_match * 100) / 100},
                   {"anchor_distance", std::round(c.anchor_distance * 100) / 100}});
  }
  return out;
}

/// What the map holds inside the boxes of the objects `ids`: voxels (all, and with an embedding)
/// and the best similarity of those to `text` (misses: was the object mapped at all?).
json mappedInside(const mapping::VoxelMap& map, const perception::TextEncoder& encoder, const std::string& text,
                  const BenchHome& h, const Eigen::Isometry3d& T_world_map, const std::vector<std::uint16_t>& ids) {
  const std::vector<float> e = encoder.encode(query::parseQuery(text).object);
  const std::vector<float> rows = query::rowSimilarities(map, e);
  json out = json::array();
  for (std::uint16_t id : ids) {
    const sim::Object* o = h.scene.find(id);
    if (!o) continue;
    const sim::Aabb box = sim::objectBounds(*o);
    int all = 0, embedded = 0;
    float best = -1;
    for (const auto& v : map.voxels) {
      const Eigen::Vector3d p = T_world_map * v.position.cast<double>();
      if (!((p.array() >= box.min.array() - 0.03).all() && (p.array() <= box.max.array() + 0.03).all())) continue;
      ++all;
      if (v.embedding_row < 0) continue;
      ++embedded;
      best = std::max(best, rows[static_cast<std::size_t>(v.embedding_row)]);
    }
    out.push_back({{"id", id}, {"voxels", all}, {"embedded", embedded}, {"best_similarity", std::round(best * 1000) / 1000}});
  }
  return out;
}

/// Labels of many generated homes: the pool that absent-label queries are drawn from.
std::vector<std::string> labelUniverse() {
  std::set<std::string> all;
  for (std::uint64_t s = 1; s <= 40; ++s) {
    sim::SceneOptions so;
    so.seed = 1000 + s;
    for (const auto& o : sim::generateScene(so).objects)
      if (o.kind != sim::ObjectKind::structure) all.insert(o.label);
  }
  return {all.begin(), all.end()};
}

/// An encoder over a synthetic map: the text embedding is a stored unit vector (latency only).
class FixedEncoder : public perception::TextEncoder {
 public:
  explicit FixedEncoder(std::vector<float> e) : e_(std::move(e)) {}
  std::vector<float> encode(std::string_view) const override { return e_; }
  perception::BackendInfo info() const override { return {"bench", "bench-random", static_cast<int>(e_.size()), true}; }

 private:
  std::vector<float> e_;
};

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5))];
}

struct Latency {
  double p50 = 0, p99 = 0, naive_p50 = 0, naive_p99 = 0, similarity_p99 = 0;
  double full_pass_p50 = 0, full_pass_p99 = 0;  ///< the same query without the coarse first pass
  std::size_t exact_rows = 0;                   ///< rows the first pass left to read exactly
  bool simd = false;
};

Latency measureLatency(int voxels, int dim, int runs) {
  std::mt19937 rng(7);
  std::normal_distribution<float> n(0, 1);
  std::uniform_real_distribution<float> pos(0, 20);
  mapping::VoxelMap m;
  m.embedding_dim = dim;
  m.voxels.resize(static_cast<std::size_t>(voxels));
  m.embeddings_f16.resize(static_cast<std::size_t>(voxels) * dim);
  std::vector<float> e(static_cast<std::size_t>(dim));
  for (int v = 0; v < voxels; ++v) {
    float norm = 0;
    for (auto& x : e) {
      x = n(rng);
      norm += x * x;
    }
    for (int k = 0; k < dim; ++k) m.embeddings_f16[static_cast<std::size_t>(v) * dim + k] = mapping::floatToHalf(e[k] / std::sqrt(norm));
    auto& vox = m.voxels[static_cast<std::size_t>(v)];
    vox.position = Eigen::Vector3f(pos(rng), pos(rng), pos(rng) / 10);
    vox.points = 30;
    vox.weight = 1;
    vox.embedding_row = v;
  }
  mapping::addCoarseRows(m);
  // The query: a blend of one voxel's embedding and noise, so a few voxels score above threshold.
  std::vector<float> q = m.embedding(12345 % static_cast<std::size_t>(voxels));
  FixedEncoder enc(q);
  query::QueryOptions o;
  o.min_similarity = 0.3f;
  o.min_points = 1;
  Latency l;
  l.simd = query::simdSimilarityAvailable();
  std::vector<double> full, full_pass, naive, sim_only;
  (void)query::rowSimilarities(m, q, o.min_similarity, &l.exact_rows);
  std::vector<std::int8_t> coarse_rows;
  std::vector<float> coarse_scale;
  for (int r = 0; r < runs; ++r) {
    auto t0 = Clock::now();
    const auto res = query::runQuery(m, enc, "thing", o);
    full.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    if (res.candidates.empty()) throw Error(Code::internal, "latency bench: the planted voxel was not found");
    // The same query reading every row in full (the coarse rows moved out and back: no copy).
    coarse_rows.swap(m.coarse_rows);
    coarse_scale.swap(m.coarse_scale);
    t0 = Clock::now();
    const auto again = query::runQuery(m, enc, "thing", o);
    full_pass.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    coarse_rows.swap(m.coarse_rows);
    coarse_scale.swap(m.coarse_scale);
    if (again.candidates.size() != res.candidates.size() || again.best_similarity != res.best_similarity)
      throw Error(Code::internal, "latency bench: the first pass changed the answer");
    t0 = Clock::now();
    (void)query::rowSimilarities(m, q);
    sim_only.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    if (r < std::max(5, runs / 10)) {
      t0 = Clock::now();
      (void)query::rowSimilaritiesNaive(m, q);
      naive.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
  }
  l.p50 = percentile(full, 0.5);
  l.p99 = percentile(full, 0.99);
  l.similarity_p99 = percentile(sim_only, 0.99);
  l.full_pass_p50 = percentile(full_pass, 0.5);
  l.full_pass_p99 = percentile(full_pass, 0.99);
  l.naive_p50 = percentile(naive, 0.5);
  l.naive_p99 = percentile(naive, 0.99);
  return l;
}

constexpr char kUsage[] =
    "usage: okrobot bench query [--seeds A-B] [--frames F] [--cache DIR] [--runs N] [--verbose] [--json]\n"
    "\n"
    "Answers every task query (pick and place) of each synthetic home on its map (labels\n"
    "backend, realism on; maps cached in DIR), plus queries for labels the home lacks, and\n"
    "times queries on a 200k-voxel 512-d float16 map (one core) next to a naive scalar loop.\n"
    "--verbose lists every query with its answer (misses are always listed, up to 60).\n";

}  // namespace

int runQueryBench(const std::vector<std::string>& args) {
  BenchCommonArgs common;
  int runs = 200;
  bool verbose = false;
  const auto status = parseBenchArgs(args, "query", kUsage, common, [&](std::size_t& i) -> std::string {
    const std::string& a = args[i];
    long long x = 0;
    if (a == "--verbose") {
      verbose = true;
    } else if (a == "--runs") {
      if (!takeBenchInt(args, i, 10, 100000, x)) return "--runs expects 10..100000";
      runs = static_cast<int>(x);
    } else {
      return unknownBenchArg(a);
    }
    return "";
  });
  if (status) return *status;

  const std::uint64_t seed_lo = common.seed_lo, seed_hi = common.seed_hi;
  const int frames = common.frames;
  const fs::path cache = common.cache;
  const bool as_json = common.json, quiet = common.quiet;
  try {
    PerceptionConfig pc;
    const auto backend = perception::makeBackend(pc);  // labels, realism on
    const std::vector<std::string> universe = labelUniverse();
    ThreadPool pool(0);
    int queries = 0, top1 = 0, absent = 0, absent_right = 0, needless_ambiguous = 0, queries_seen = 0, top1_seen = 0;
    json failures = json::array();
    json per_seed = json::array();
    for (std::uint64_t seed = seed_lo; seed <= seed_hi; ++seed) {
      const BenchHome h = prepareHome(seed, frames, cache, quiet);
      const mapping::MapResult m = cachedMap(h, *backend, pool, cache);
      const Eigen::Isometry3d T_world_map = h.T_world_file * m.T_scan_map;
      // The objects the scan saw (>= 30 high-confidence LiDAR pixels along the walk, as bench map
      // counts them): a query about one it never saw cannot be answered from any map of it.
      const ScanVisibility vis = scanVisibility(h, nullptr, m.options, pool);
      const auto scan_saw = [&](const std::vector<std::uint16_t>& ids) {
        return std::all_of(ids.begin(), ids.end(), [&](std::uint16_t id) {
          return std::binary_search(vis.objects_seen.begin(), vis.objects_seen.end(), id);
        });
      };
      sim::TaskOptions to;
      to.seed = seed;
      const auto tasks = sim::generateTasks(h.scene, to);
      int seed_q = 0, seed_ok = 0;
      for (const auto& t : tasks) {
        for (const sim::TaskQuery* tq : {&t.pick, &t.place}) {
          const auto r = query::runQuery(m.voxels, *backend->textEncoder(), tq->text);
          bool ok = false;
          if (tq->kind == sim::QueryKind::ambiguous) {
            ok = r.status == query::QueryStatus::ambiguous &&
                 std::any_of(r.candidates.begin(), r.candidates.end(),
                             [&](const auto& c) { return candidateIs(c, h, T_world_map, tq->matches); });
          } else {
            // The top-1 candidate must be the intended object (an "ambiguous" answer counts when
            // its first candidate is right: a person confirms it with one click).
            ok = !r.candidates.empty() && r.status != query::QueryStatus::not_found &&
                 candidateIs(r.candidates.front(), h, T_world_map, tq->matches);
            if (ok && r.status == query::QueryStatus::ambiguous) ++needless_ambiguous;
          }
          if (verbose && !as_json)
            std::printf("  %s %-9s %-10s %s -> %s\n", ok ? "ok  " : "MISS", sim::queryKindName(tq->kind),
                        query::statusName(r.status), quoteInput(tq->text).c_str(),
                        dumpJson(describeCandidates(r, h, T_world_map)).c_str());
          ++queries;
          ++seed_q;
          top1 += ok;
          const bool seen = scan_saw(tq->matches);
          queries_seen += seen;
          top1_seen += ok && seen;
          seed_ok += ok;
          if (!ok && failures.size() < 60) {
            std::string intended;
            for (std::uint16_t id : tq->matches)
              if (const sim::Object* o = h.scene.find(id)) intended += (intended.empty() ? "" : ",") + o->label + "#" + std::to_string(id);
            failures.push_back({{"seed", seed}, {"query", tq->text}, {"kind", sim::queryKindName(tq->kind)},
                                {"status", query::statusName(r.status)}, {"reason", r.reason}, {"intended", intended},
                                {"best_similarity", std::round(r.best_similarity * 1000) / 1000},
                                {"top", describeCandidates(r, h, T_world_map)},
                                {"seen_by_scan", seen},
                                {"mapped", mappedInside(m.voxels, *backend->textEncoder(), tq->text, h, T_world_map, tq->matches)}});
          }
        }
      }
      std::set<std::string> present;
      for (const auto& o : h.scene.objects) present.insert(o.label);
      int asked = 0;
      for (const auto& label : universe) {
        if (present.count(label) || asked >= 10) continue;
        const auto r = query::runQuery(m.voxels, *backend->textEncoder(), label);
        ++asked;
        ++absent;
        const bool ok = r.status == query::QueryStatus::not_found;
        if (verbose && !as_json)
          std::printf("  %s %-9s %-10s %s -> %s\n", ok ? "ok  " : "MISS", "absent", query::statusName(r.status),
                      quoteInput(label).c_str(), dumpJson(describeCandidates(r, h, T_world_map)).c_str());
        absent_right += ok;
        if (!ok && failures.size() < 60)
          failures.push_back({{"seed", seed}, {"query", label}, {"kind", "absent"}, {"status", query::statusName(r.status)},
                              {"best_similarity", std::round(r.best_similarity * 1000) / 1000},
                              {"top", describeCandidates(r, h, T_world_map)}});
      }
      per_seed.push_back({{"seed", seed}, {"queries", seed_q}, {"top1", seed_ok}, {"absent", asked}});
      if (!quiet && !as_json)
        std::printf("seed %llu: %d/%d task queries right, %d absent labels asked\n", static_cast<unsigned long long>(seed),
                    seed_ok, seed_q, asked);
    }
    const Latency lat = measureLatency(200000, 512, runs);
    const json out = {{"top1_accuracy", queries ? static_cast<double>(top1) / queries : 0.0},
                      {"top1_accuracy_seen", queries_seen ? static_cast<double>(top1_seen) / queries_seen : 0.0},
                      {"queries_seen", queries_seen},
                      {"not_found_accuracy", absent ? static_cast<double>(absent_right) / absent : 0.0},
                      {"query_p50_ms", lat.p50},
                      {"query_p99_ms", lat.p99},
                      {"naive_p99_ms", lat.naive_p99},
                      {"naive_p50_ms", lat.naive_p50},
                      {"similarity_p99_ms", lat.similarity_p99},
                      {"full_pass_p50_ms", lat.full_pass_p50},
                      {"full_pass_p99_ms", lat.full_pass_p99},
                      {"first_pass_exact_rows", lat.exact_rows},
                      {"simd", lat.simd},
                      {"queries", queries},
                      {"ambiguous_but_right", needless_ambiguous},
                      {"absent_queries", absent},
                      {"latency_map", {{"voxels", 200000}, {"dim", 512}, {"float16", true}, {"threads", 1}}},
                      {"per_seed", per_seed},
                      {"failures", failures}};
    if (as_json) {
      std::printf("%s\n", dumpJson(out).c_str());
    } else {
      std::printf("top-1 %.3f (%d queries; %.3f of the %d whose objects the scan saw), not_found %.3f (%d), latency p50 %.2f ms p99 %.2f ms (reading every row in full: p50 %.2f p99 %.2f; naive p99 %.1f ms, %s)\n",
                  out["top1_accuracy"].get<double>(), queries, out["top1_accuracy_seen"].get<double>(), queries_seen,
                  out["not_found_accuracy"].get<double>(), absent, lat.p50,
                  lat.p99, lat.full_pass_p50, lat.full_pass_p99, lat.naive_p99, lat.simd ? "F16C/AVX2" : "portable");
      for (const auto& f : failures) std::printf("  miss: %s\n", dumpJson(f).c_str());
    }
    return 0;
  } catch (const Error& e) {
    std::fprintf(stderr, "okrobot bench query: %s\n", e.what());
    return 1;
  }
}

}  // namespace okrobot::cli
