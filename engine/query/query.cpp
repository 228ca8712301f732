#include "engine/query/query.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <unordered_map>

#include "engine/core/error.h"
#include "engine/query/color.h"
#include "engine/query/similarity.h"

namespace okrobot::query {

namespace {

std::vector<std::string> words(std::string_view text) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (std::isalnum(u) || c == '-' || c == '\'' || u >= 0x80) {
      cur.push_back(static_cast<char>(std::tolower(u)));
    } else if (!cur.empty()) {
      out.push_back(cur);
      cur.clear();
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

bool isColor(const std::string& w) {
  const auto& c = colorWords();
  return std::find(c.begin(), c.end(), w) != c.end();
}

// Words that carry no object: articles, verbs of the command, politeness.
bool isFiller(const std::string& w) {
  static const char* kFiller[] = {"the", "a", "an", "my", "some", "this", "that", "please", "pick", "up",
                                  "grab", "get", "find", "fetch", "take", "bring", "me", "colored", "coloured"};
  for (const char* f : kFiller)
    if (w == f) return true;
  return false;
}

void splitPart(const std::vector<std::string>& ws, std::size_t from, std::size_t to, std::string& object,
               std::string& color) {
  std::string obj;
  for (std::size_t i = from; i < to; ++i) {
    if (isFiller(ws[i])) continue;
    if (color.empty() && isColor(ws[i])) {
      color = ws[i];
      continue;
    }
    obj += (obj.empty() ? "" : " ") + ws[i];
  }
  object = obj;
}

struct Component {
  std::vector<std::uint32_t> voxels;  // indices into map.voxels
};

std::int64_t cellKey(const Eigen::Vector3f& p, double size) {
  const auto ix = static_cast<std::int64_t>(std::floor(p.x() / size)) + (1 << 20);
  const auto iy = static_cast<std::int64_t>(std::floor(p.y() / size)) + (1 << 20);
  const auto iz = static_cast<std::int64_t>(std::floor(p.z() / size)) + (1 << 20);
  return iz << 42 | iy << 21 | ix;
}

// Voxels above `floor`, grouped by connectivity within two voxels.
std::vector<Component> components(const mapping::VoxelMap& map, const std::vector<float>& voxel_sim, float floor) {
  std::unordered_map<std::int64_t, std::uint32_t> index;
  std::vector<std::uint32_t> members;
  for (std::uint32_t v = 0; v < map.voxels.size(); ++v)
    if (voxel_sim[v] >= floor) {
      index.emplace(cellKey(map.voxels[v].position, map.voxel_size), static_cast<std::uint32_t>(members.size()));
      members.push_back(v);
    }
  std::vector<int> label(members.size(), -1);
  std::vector<Component> out;
  std::vector<std::uint32_t> stack;
  for (std::uint32_t m = 0; m < members.size(); ++m) {
    if (label[m] >= 0) continue;
    const int id = static_cast<int>(out.size());
    out.emplace_back();
    label[m] = id;
    stack.assign(1, m);
    while (!stack.empty()) {
      const std::uint32_t cur = stack.back();
      stack.pop_back();
      out[id].voxels.push_back(members[cur]);
      const std::int64_t key = cellKey(map.voxels[members[cur]].position, map.voxel_size);
      // Neighbours up to two voxels away: a one-voxel gap (an occluded strip, a missed
      // detection) does not split an object.
      for (std::int64_t dz = -2; dz <= 2; ++dz)
        for (std::int64_t dy = -2; dy <= 2; ++dy)
          for (std::int64_t dx = -2; dx <= 2; ++dx) {
            const auto it = index.find(key + (dz << 42) + (dy << 21) + dx);
            if (it == index.end() || label[it->second] >= 0) continue;
            label[it->second] = id;
            stack.push_back(it->second);
          }
    }
  }
  return out;
}

Candidate summarize(const mapping::VoxelMap& map, const Component& c, const std::vector<float>& voxel_sim) {
  Candidate out;
  double wsum = 0, ssum = 0, r = 0, g = 0, b = 0, csum = 0;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  out.min = Eigen::Vector3f::Constant(1e30f);
  out.max = Eigen::Vector3f::Constant(-1e30f);
  const float half = static_cast<float>(map.voxel_size / 2);
  for (std::uint32_t v : c.voxels) {
    const auto& vox = map.voxels[v];
    const double w = std::max(vox.weight, 1e-6f);
    wsum += w;
    ssum += w * voxel_sim[v];
    centre += w * vox.position.cast<double>();
    out.min = out.min.cwiseMin(vox.position - Eigen::Vector3f::Constant(half));
    out.max = out.max.cwiseMax(vox.position + Eigen::Vector3f::Constant(half));
    r += static_cast<double>(vox.rgb[0]) * vox.points;
    g += static_cast<double>(vox.rgb[1]) * vox.points;
    b += static_cast<double>(vox.rgb[2]) * vox.points;
    csum += vox.points;
    out.points += vox.points;
    if (vox.best.frame >= 0 && (out.best.frame < 0 || vox.best.score > out.best.score)) out.best = vox.best;
  }
  out.voxels = static_cast<int>(c.voxels.size());
  out.center = (centre / wsum).cast<float>();
  out.similarity = static_cast<float>(ssum / wsum);
  if (csum > 0)
    out.rgb = {static_cast<std::uint8_t>(std::lround(r / csum)), static_cast<std::uint8_t>(std::lround(g / csum)),
               static_cast<std::uint8_t>(std::lround(b / csum))};
  return out;
}

// Per-voxel similarity (voxels without an embedding: -1).
std::vector<float> voxelSimilarities(const mapping::VoxelMap& map, const std::vector<float>& text) {
  const std::vector<float> rows = rowSimilarities(map, text);
  std::vector<float> out(map.voxels.size(), -1.0f);
  for (std::size_t v = 0; v < map.voxels.size(); ++v)
    if (map.voxels[v].embedding_row >= 0) out[v] = rows[static_cast<std::size_t>(map.voxels[v].embedding_row)];
  return out;
}

// Pieces of one object seen apart (a counter behind a chair, a bed behind its pillows) join
// when the gap between their boxes is small for their size: 0.1 m, or half the larger piece's
// longest side. Two mugs 20 cm apart stay two.
std::vector<Component> joinPieces(const mapping::VoxelMap& map, std::vector<Component> parts) {
  auto bounds = [&](const Component& c) {
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = Eigen::Vector3f::Constant(-1e30f);
    for (std::uint32_t v : c.voxels) {
      lo = lo.cwiseMin(map.voxels[v].position);
      hi = hi.cwiseMax(map.voxels[v].position);
    }
    return std::pair{lo, hi};
  };
  bool merged = true;
  while (merged && parts.size() > 1) {
    merged = false;
    for (std::size_t a = 0; a < parts.size() && !merged; ++a) {
      const auto [alo, ahi] = bounds(parts[a]);
      for (std::size_t b = a + 1; b < parts.size() && !merged; ++b) {
        const auto [blo, bhi] = bounds(parts[b]);
        const float gap = (alo - bhi).cwiseMax(blo - ahi).cwiseMax(Eigen::Vector3f::Zero()).norm();
        const float size = std::max((ahi - alo).maxCoeff(), (bhi - blo).maxCoeff());
        if (gap <= std::max(0.1f, 0.5f * size)) {
          parts[a].voxels.insert(parts[a].voxels.end(), parts[b].voxels.begin(), parts[b].voxels.end());
          parts.erase(parts.begin() + static_cast<long>(b));
          merged = true;
        }
      }
    }
  }
  return parts;
}

// Ranked candidates of one part of the query.
std::vector<Candidate> rankPart(const mapping::VoxelMap& map, const std::vector<float>& voxel_sim,
                                const std::string& color, float threshold, const QueryOptions& o) {
  std::vector<Candidate> out;
  for (const Component& c : joinPieces(map, components(map, voxel_sim, threshold))) {
    Candidate cand = summarize(map, c, voxel_sim);
    if (static_cast<int>(cand.points) < o.min_points || cand.similarity < threshold) continue;
    cand.score = cand.similarity;
    if (!color.empty()) {
      cand.color_match = static_cast<float>(colorMatch(color, srgbToLab(cand.rgb[0], cand.rgb[1], cand.rgb[2])).value_or(0));
      cand.score += static_cast<float>(o.color_weight) * cand.color_match;
    }
    out.push_back(cand);
  }
  std::sort(out.begin(), out.end(), [](const Candidate& a, const Candidate& b) {
    return a.score != b.score ? a.score > b.score : a.points > b.points;
  });
  return out;
}

}  // namespace

const char* relationName(Relation r) {
  switch (r) {
    case Relation::none: return "";
    case Relation::on: return "on";
    case Relation::in: return "in";
    case Relation::near: return "near";
    case Relation::from: return "from";
    case Relation::next_to: return "next_to";
  }
  return "";
}

const char* statusName(QueryStatus s) {
  switch (s) {
    case QueryStatus::found: return "found";
    case QueryStatus::ambiguous: return "ambiguous";
    case QueryStatus::not_found: return "not_found";
  }
  return "not_found";
}

ParsedQuery parseQuery(std::string_view text) {
  const std::vector<std::string> ws = words(text);
  ParsedQuery q;
  // The first relation word splits the text: "A on B", "A on top of B", "A next to B", ...
  std::size_t split = ws.size(), skip = 0;
  for (std::size_t i = 1; i + 1 < ws.size() && split == ws.size(); ++i) {
    const std::string& w = ws[i];
    if (w == "on") {
      q.relation = Relation::on;
      split = i;
      skip = (i + 2 < ws.size() && ws[i + 1] == "top" && ws[i + 2] == "of") ? 3 : 1;
    } else if (w == "in" || w == "inside") {
      q.relation = Relation::in;
      split = i;
      skip = (i + 1 < ws.size() && ws[i + 1] == "of") ? 2 : 1;
    } else if (w == "near" || w == "by" || w == "beside") {
      q.relation = Relation::near;
      split = i;
      skip = 1;
    } else if (w == "from" || w == "off") {
      q.relation = Relation::from;
      split = i;
      skip = 1;
    } else if (w == "next" && ws[i + 1] == "to") {
      q.relation = Relation::next_to;
      split = i;
      skip = 2;
    }
  }
  splitPart(ws, 0, split, q.object, q.color);
  if (split < ws.size()) splitPart(ws, split + skip, ws.size(), q.anchor, q.anchor_color);
  if (q.relation != Relation::none && q.anchor.empty()) q.relation = Relation::none;
  return q;
}

float defaultMinSimilarity(const perception::BackendInfo& info) {
  if (info.model_id.rfind("lexical", 0) == 0) return 0.6f;
  if (info.model_id.find("owlvit") != std::string::npos || info.model_id.find("clip") != std::string::npos) return 0.2f;
  return 0.25f;
}

QueryResult runQuery(const mapping::VoxelMap& map, const perception::TextEncoder& encoder, std::string_view text,
                     const QueryOptions& o) {
  if (o.k < 1 || o.k > 50) throw Error(Code::invalid_argument, "k must be within 1..50", "k");
  if (map.embedding_dim == 0 || map.embeddingRows() == 0)
    throw Error(Code::conflict, "this map has no semantic features (built with the none backend): it cannot be queried",
                "map");
  QueryResult result;
  result.parsed = parseQuery(text);
  if (result.parsed.object.empty())
    throw Error(Code::invalid_argument, "the query names no object", "text");
  result.threshold = o.min_similarity > 0 ? o.min_similarity : defaultMinSimilarity(encoder.info());

  const std::vector<float> sim = voxelSimilarities(map, encoder.encode(result.parsed.object));
  for (float s : sim) result.best_similarity = std::max(result.best_similarity, s);
  std::vector<Candidate> cands = rankPart(map, sim, result.parsed.color, result.threshold, o);
  if (cands.empty()) {
    result.status = QueryStatus::not_found;
    result.reason = "nothing in this map looks like '" + result.parsed.object + "' (best similarity " +
                    std::to_string(result.best_similarity).substr(0, 5) + ", needs " +
                    std::to_string(result.threshold).substr(0, 5) + ")";
    return result;
  }

  if (result.parsed.relation != Relation::none) {
    // The method: top-10 of A, top-50 voxels of B, the A whose nearest B voxel is closest.
    const std::vector<float> anchor_sim = voxelSimilarities(map, encoder.encode(result.parsed.anchor));
    std::vector<Candidate> anchors = rankPart(map, anchor_sim, result.parsed.anchor_color, result.threshold, o);
    if (anchors.empty()) {
      result.status = QueryStatus::not_found;
      result.reason = "found '" + result.parsed.object + "' but nothing that looks like '" + result.parsed.anchor + "'";
      result.candidates.assign(cands.begin(), cands.begin() + std::min<std::size_t>(cands.size(), o.k));
      return result;
    }
    std::vector<std::uint32_t> order;
    for (std::uint32_t v = 0; v < map.voxels.size(); ++v)
      if (anchor_sim[v] >= result.threshold) order.push_back(v);
    const std::size_t top = std::min<std::size_t>(order.size(), static_cast<std::size_t>(o.top_anchor));
    std::partial_sort(order.begin(), order.begin() + static_cast<long>(top), order.end(),
                      [&](std::uint32_t a, std::uint32_t b) { return anchor_sim[a] > anchor_sim[b]; });
    order.resize(top);
    if (cands.size() > static_cast<std::size_t>(o.top_object)) cands.resize(static_cast<std::size_t>(o.top_object));
    for (Candidate& c : cands) {
      float best = 1e30f;
      for (std::uint32_t v : order) {
        // Distance from the anchor voxel to the candidate's box (0 inside it).
        const Eigen::Vector3f p = map.voxels[v].position;
        const Eigen::Vector3f d = (c.min - p).cwiseMax(p - c.max).cwiseMax(Eigen::Vector3f::Zero());
        best = std::min(best, d.norm());
      }
      c.anchor_distance = best;
    }
    std::stable_sort(cands.begin(), cands.end(), [](const Candidate& a, const Candidate& b) {
      return a.anchor_distance < b.anchor_distance;
    });
    // The anchor reported: the anchor candidate nearest to the chosen object.
    const Candidate& chosen = cands.front();
    std::size_t nearest = 0;
    float nearest_d = 1e30f;
    for (std::size_t i = 0; i < anchors.size(); ++i) {
      const float d = (anchors[i].center - chosen.center).norm();
      if (d < nearest_d) {
        nearest_d = d;
        nearest = i;
      }
    }
    result.anchor = anchors[nearest];
    // Ambiguous when another object is about as close to the anchor (within 10 cm).
    int tied = 1;
    while (tied < static_cast<int>(cands.size()) && cands[tied].anchor_distance - chosen.anchor_distance < 0.03f &&
           cands[tied].points * 5 >= chosen.points)
      ++tied;
    result.status = tied > 1 ? QueryStatus::ambiguous : QueryStatus::found;
    if (tied > 1)
      result.reason = std::to_string(tied) + " objects look like '" + result.parsed.object + "' at about the same distance from '" +
                      result.parsed.anchor + "': choose one";
  } else {
    int tied = 1;
    // A tie needs a real rival: close in score and at least a fifth of the best one's evidence
    // (a few stray voxels of a confused detection are not a second object).
    while (tied < static_cast<int>(cands.size()) && cands.front().score - cands[tied].score <= o.ambiguity_margin &&
           cands[tied].points * 5 >= cands.front().points)
      ++tied;
    result.status = tied > 1 ? QueryStatus::ambiguous : QueryStatus::found;
    if (tied > 1)
      result.reason = std::to_string(tied) + " distinct objects match '" +
                      (result.parsed.color.empty() ? "" : result.parsed.color + " ") + result.parsed.object +
                      "' about equally well: choose one";
  }
  if (cands.size() > static_cast<std::size_t>(o.k)) cands.resize(static_cast<std::size_t>(o.k));
  result.candidates = std::move(cands);
  return result;
}

}  // namespace okrobot::query
