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

// Rooms: words that say where, not what. Maps know no rooms.
bool isRoomPhrase(std::string_view phrase) {
  static const char* kRooms[] = {"kitchen",     "bedroom", "second bedroom", "bathroom", "living room", "dining room",
                                 "office",      "hallway", "hall",           "garage",   "laundry room", "study",
                                 "guest room",  "nursery", "playroom",       "den"};
  for (const char* r : kRooms)
    if (phrase == r) return true;
  return false;
}

// "kitchen sink" -> "sink" (and the room in `room`); "" when the phrase does not start with a
// room followed by more words.
std::string withoutLeadingRoom(const std::string& phrase, std::string& room) {
  for (std::size_t cut = phrase.find(' '); cut != std::string::npos; cut = phrase.find(' ', cut + 1))
    if (isRoomPhrase(std::string_view(phrase).substr(0, cut))) {
      room = phrase.substr(0, cut);
      return phrase.substr(cut + 1);
    }
  return "";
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
  // A colour word with nothing after it names the thing itself ("the orange" is the fruit,
  // "the orange on the table" too): it is the object, not a colour.
  if (obj.empty() && !color.empty()) {
    obj = color;
    color.clear();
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

// Per-voxel similarity to one text (voxels without an embedding: -1) and the map's typical
// detection rate.
struct VoxelScores {
  std::vector<float> sim;
  /// Weight-weighted mean over the voxels of weight / points: how often, typically, the detector
  /// covered a detected voxel when the scan saw it (labels backend ~0.7; real detectors, whose
  /// scores are lower, less). The reference for "supported by few views".
  double typical_rate = 0;
};

// Whether voxel `v` may belong to a candidate of this text.
bool eligible(const mapping::VoxelMap& map, const VoxelScores& scores, std::uint32_t v, float floor,
              double min_rate) {
  return scores.sim[v] >= floor && map.voxels[v].detectionRate() >= min_rate;
}

// Eligible voxels, grouped by connectivity within two voxels.
std::vector<Component> components(const mapping::VoxelMap& map, const VoxelScores& scores, float floor,
                                  double min_rate) {
  std::unordered_map<std::int64_t, std::uint32_t> index;
  std::vector<std::uint32_t> members;
  for (std::uint32_t v = 0; v < map.voxels.size(); ++v)
    if (eligible(map, scores, v, floor, min_rate)) {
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
      // Touching voxels (26-neighbours); pieces split by gaps join later, by their size
      // (joinPieces), so that two apples a voxel apart stay two.
      for (std::int64_t dz = -1; dz <= 1; ++dz)
        for (std::int64_t dy = -1; dy <= 1; ++dy)
          for (std::int64_t dx = -1; dx <= 1; ++dx) {
            const auto it = index.find(key + (dz << 42) + (dy << 21) + dx);
            if (it == index.end() || label[it->second] >= 0) continue;
            label[it->second] = id;
            stack.push_back(it->second);
          }
    }
  }
  return out;
}

Candidate summarize(const mapping::VoxelMap& map, const Component& c, const std::vector<float>& voxel_sim,
                    double typical_rate) {
  Candidate out;
  double wsum = 0, ssum = 0, r = 0, g = 0, b = 0, csum = 0, detected = 0, observed = 0, rsum = 0;
  // The centre weighs each voxel by its detection rate, not by its weight: a book lying on a high
  // shelf shows the camera its front edge face-on (800 pixels a voxel) and its top at a grazing
  // angle (80), and pixel-weighted its centre sat on the edge, 11 cm off.
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  out.min = Eigen::Vector3f::Constant(1e30f);
  out.max = Eigen::Vector3f::Constant(-1e30f);
  const float half = static_cast<float>(map.voxel_size / 2);
  for (std::uint32_t v : c.voxels) {
    const auto& vox = map.voxels[v];
    const double w = std::max(vox.weight, 1e-6f);
    wsum += w;
    ssum += w * voxel_sim[v];
    detected += vox.weight;
    observed += vox.points;
    const double rate = std::max(vox.detectionRate(), 1e-9);
    rsum += rate;
    centre += rate * vox.position.cast<double>();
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
  out.center = (centre / rsum).cast<float>();
  out.similarity = static_cast<float>(ssum / wsum);
  out.support = observed > 0 && typical_rate > 0 ? static_cast<float>(detected / observed / typical_rate) : 0.0f;
  if (csum > 0)
    out.rgb = {static_cast<std::uint8_t>(std::lround(r / csum)), static_cast<std::uint8_t>(std::lround(g / csum)),
               static_cast<std::uint8_t>(std::lround(b / csum))};
  return out;
}

// Exact similarity for the voxels that may reach `floor` (and the best one); a value under both
// for the rest.
VoxelScores voxelSimilarities(const mapping::VoxelMap& map, const std::vector<float>& text, float floor) {
  const std::vector<float> rows = rowSimilarities(map, text, floor);
  VoxelScores out;
  out.sim.assign(map.voxels.size(), -1.0f);
  double rate_sum = 0, weight_sum = 0;
  for (std::size_t v = 0; v < map.voxels.size(); ++v) {
    const mapping::Voxel& vox = map.voxels[v];
    if (vox.embedding_row < 0) continue;
    out.sim[v] = rows[static_cast<std::size_t>(vox.embedding_row)];
    rate_sum += static_cast<double>(vox.weight) * vox.detectionRate();
    weight_sum += vox.weight;
  }
  out.typical_rate = weight_sum > 0 ? rate_sum / weight_sum : 0;
  return out;
}

// Pieces of one object seen apart (a counter behind a chair, a bed behind its pillows) join
// when the gap between their boxes is small for their size: half the larger piece's longest
// side, at least 1.5 voxels. Two mugs 20 cm apart stay two, and so do two apples with a bowl's
// wall between them.
std::vector<Component> joinPieces(const mapping::VoxelMap& map, std::vector<Component> parts) {
  // Bounds are of voxel centres: one empty voxel between two pieces is a centre gap of two
  // voxel sizes; small objects join only across less (diagonal contact).
  const float gap_floor = static_cast<float>(1.5 * map.voxel_size);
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
        if (gap <= std::max(gap_floor, 0.5f * size)) {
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
// Candidates: eligible voxels (similarity >= floor, detection rate not far under the map's
// typical) grouped into objects; kept when similar enough as a whole (>= found) and supported
// by the detector about as often as objects usually are.
std::vector<Candidate> rankPart(const mapping::VoxelMap& map, const VoxelScores& scores, const std::string& color,
                                float floor, float found, const QueryOptions& o) {
  std::vector<Candidate> out;
  const double min_rate = o.min_relative_support * scores.typical_rate;
  for (const Component& c : joinPieces(map, components(map, scores, floor, min_rate))) {
    Candidate cand = summarize(map, c, scores.sim, scores.typical_rate);
    if (static_cast<int>(cand.points) < o.min_points || cand.similarity < found ||
        cand.support < o.min_relative_support)
      continue;
    cand.score = cand.similarity;
    if (!color.empty()) {
      cand.color_match = static_cast<float>(colorMatch(color, srgbToLab(cand.rgb[0], cand.rgb[1], cand.rgb[2])).value_or(0));
      cand.score += static_cast<float>(o.color_weight) * cand.color_match;
    }
    out.push_back(cand);
  }
  std::sort(out.begin(), out.end(), [](const Candidate& a, const Candidate& b) {
    return a.score != b.score ? a.score > b.score : a.voxels > b.voxels;
  });
  // A fragment (under a fifth of the size, in voxels, of a candidate that scores within the
  // ambiguity margin of it) does not lead: a few voxels a mask spilled onto the wall behind an
  // object score as high as the object itself. It moves behind the first such larger one.
  for (std::size_t i = 0; i < out.size(); ++i)
    for (std::size_t guard = 0; guard < out.size(); ++guard) {
      std::size_t larger = i;
      for (std::size_t j = i + 1; j < out.size() && larger == i; ++j)
        if (out[i].score - out[j].score <= o.ambiguity_margin && out[i].voxels * 5 < out[j].voxels) larger = j;
      if (larger == i) break;
      std::rotate(out.begin() + static_cast<long>(i), out.begin() + static_cast<long>(i) + 1,
                  out.begin() + static_cast<long>(larger) + 1);
    }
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
  if (q.relation != Relation::none && isRoomPhrase(q.anchor)) {
    // "the mug in the kitchen": a place, not an object to measure distances to.
    q.room = q.anchor;
    q.anchor.clear();
    q.anchor_color.clear();
    q.relation = Relation::none;
  }
  return q;
}

float defaultMinSimilarity(const perception::BackendInfo& info) {
  if (info.model_id.rfind("lexical", 0) == 0) return 0.6f;
  if (info.model_id.find("owlvit") != std::string::npos || info.model_id.find("clip") != std::string::npos) return 0.2f;
  return 0.25f;
}

float defaultFoundSimilarity(const perception::BackendInfo& info) {
  // The lexical encoder is a bag of words plus light trigrams: one shared word of two
  // ("can" / "trash can") gives 0.67-0.69, the same text 1. Between the two, with room for
  // voxels whose embedding mixes in a neighbour's label.
  if (info.model_id.rfind("lexical", 0) == 0) return 0.72f;
  return defaultMinSimilarity(info);
}

namespace {

// How far candidate `c` is from standing in `relation` to anchor `a`, metres (0: it does).
// "on"/"in"/"from": its centre over the anchor's footprint, its bottom not above the anchor's
// top, its centre not under the anchor's bottom. "near"/"next to": the gap between the boxes.
float relationDistance(Relation relation, const Candidate& c, const Candidate& a) {
  if (relation == Relation::on || relation == Relation::in || relation == Relation::from) {
    const Eigen::Vector2f p = c.center.head<2>();
    const Eigen::Vector2f out_xy =
        (a.min.head<2>() - p).cwiseMax(p - a.max.head<2>()).cwiseMax(Eigen::Vector2f::Zero());
    const float above = std::max(0.0f, c.min.z() - a.max.z());
    const float below = std::max(0.0f, a.min.z() - c.center.z());
    return std::sqrt(out_xy.squaredNorm() + (above + below) * (above + below));
  }
  return (c.min - a.max).cwiseMax(a.min - c.max).cwiseMax(Eigen::Vector3f::Zero()).norm();
}

std::string shortNumber(float x) { return std::to_string(x).substr(0, 5); }

}  // namespace

QueryResult runQuery(const mapping::VoxelMap& map, const perception::TextEncoder& encoder, std::string_view text,
                     const QueryOptions& o) {
  if (o.k < 1 || o.k > 50) throw Error(Code::invalid_argument, "k must be within 1..50", "k");
  if (!(o.max_on_distance >= 0) || !(o.max_near_distance >= 0))
    throw Error(Code::invalid_argument, "the relation distances must be >= 0", "max_on_distance");
  if (!(o.min_relative_support >= 0 && o.min_relative_support <= 1))
    throw Error(Code::invalid_argument, "min_relative_support must be within 0..1", "min_relative_support");
  if (map.embedding_dim == 0 || map.embeddingRows() == 0)
    throw Error(Code::conflict, "this map has no semantic features (built with the none backend): it cannot be queried",
                "map");
  QueryResult result;
  result.parsed = parseQuery(text);
  if (result.parsed.object.empty())
    throw Error(Code::invalid_argument, "the query names no object", "text");
  const perception::BackendInfo info = encoder.info();
  result.threshold = o.min_similarity > 0 ? o.min_similarity : defaultFoundSimilarity(info);
  const float floor = std::min(result.threshold, defaultMinSimilarity(info));

  // Candidates of one phrase; a phrase that matches nothing as a whole and starts with a room
  // ("kitchen sink") is tried again without it: the room says where, the rest what.
  auto findPart = [&](std::string& phrase, const std::string& color, VoxelScores& scores, float* best) {
    scores = voxelSimilarities(map, encoder.encode(phrase), floor);
    if (best)
      for (float x : scores.sim) *best = std::max(*best, x);
    std::vector<Candidate> found = rankPart(map, scores, color, floor, result.threshold, o);
    std::string room;
    const std::string rest = found.empty() ? withoutLeadingRoom(phrase, room) : "";
    if (!rest.empty()) {
      VoxelScores again = voxelSimilarities(map, encoder.encode(rest), floor);
      std::vector<Candidate> other = rankPart(map, again, color, floor, result.threshold, o);
      if (!other.empty()) {
        phrase = rest;
        result.parsed.room = room;
        scores = std::move(again);
        found = std::move(other);
      }
    }
    return found;
  };

  VoxelScores scores;
  std::vector<Candidate> cands = findPart(result.parsed.object, result.parsed.color, scores, &result.best_similarity);
  const std::string room_note =
      result.parsed.room.empty() ? "" : " (this map knows no rooms: '" + result.parsed.room + "' was not used)";
  if (cands.empty()) {
    result.status = QueryStatus::not_found;
    result.reason = "nothing in this map looks like '" + result.parsed.object + "' (best similarity " +
                    shortNumber(result.best_similarity) + ", needs " + shortNumber(result.threshold) + ")";
    if (result.best_similarity >= result.threshold)
      result.reason += result.parsed.color.empty()
                           ? ": the voxels that match were inside a detection too rarely to count as an object"
                           : ": the voxels that match are not " + result.parsed.color +
                                 ", or were inside a detection too rarely to count as an object";
    return result;
  }

  if (result.parsed.relation != Relation::none) {
    // The method: top-10 of A, then the A nearest to B. B is taken as whole objects (its
    // candidates, at most top_anchor) rather than its top-50 voxels: many voxels tie at the top
    // (every voxel of every B), and stray ones sit on other things.
    VoxelScores anchor_scores;
    std::vector<Candidate> anchors = findPart(result.parsed.anchor, result.parsed.anchor_color, anchor_scores, nullptr);
    if (anchors.empty()) {
      result.status = QueryStatus::not_found;
      result.reason = "found '" + result.parsed.object + "' but nothing that looks like '" + result.parsed.anchor + "'";
      result.candidates.assign(cands.begin(), cands.begin() + std::min<std::size_t>(cands.size(), o.k));
      return result;
    }
    if (anchors.size() > static_cast<std::size_t>(o.top_anchor)) anchors.resize(static_cast<std::size_t>(o.top_anchor));
    if (cands.size() > static_cast<std::size_t>(o.top_object)) cands.resize(static_cast<std::size_t>(o.top_object));
    std::vector<std::size_t> nearest_anchor(cands.size(), 0);
    for (std::size_t i = 0; i < cands.size(); ++i) {
      float best = 1e30f;
      for (std::size_t a = 0; a < anchors.size(); ++a) {
        const float d = relationDistance(result.parsed.relation, cands[i], anchors[a]);
        if (d < best) {
          best = d;
          nearest_anchor[i] = a;
        }
      }
      cands[i].anchor_distance = best;
    }
    std::vector<std::size_t> order(cands.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return cands[a].anchor_distance < cands[b].anchor_distance; });
    std::vector<Candidate> sorted;
    for (std::size_t i : order) sorted.push_back(cands[i]);
    result.anchor = anchors[nearest_anchor[order.front()]];
    cands = std::move(sorted);
    const Candidate& chosen = cands.front();
    const bool support = result.parsed.relation == Relation::on || result.parsed.relation == Relation::in ||
                         result.parsed.relation == Relation::from;
    if (chosen.anchor_distance > (support ? o.max_on_distance : o.max_near_distance)) {
      result.status = QueryStatus::not_found;
      std::string words = relationName(result.parsed.relation);
      std::replace(words.begin(), words.end(), '_', ' ');
      result.reason = "no '" + result.parsed.object + "' in this map is " + words + " '" +
                      result.parsed.anchor + "': the nearest is " + shortNumber(chosen.anchor_distance).substr(0, 4) +
                      " m from it";
      result.candidates.assign(cands.begin(), cands.begin() + std::min<std::size_t>(cands.size(), o.k));
      return result;
    }
    // Ambiguous when another object of some size stands about as well to the anchor (3 cm).
    int tied = 1;
    while (tied < static_cast<int>(cands.size()) && cands[tied].anchor_distance - chosen.anchor_distance < 0.03f &&
           cands[tied].voxels * 5 >= chosen.voxels)
      ++tied;
    result.status = tied > 1 ? QueryStatus::ambiguous : QueryStatus::found;
    if (tied > 1)
      result.reason = std::to_string(tied) + " objects look like '" + result.parsed.object + "' at about the same distance from '" +
                      result.parsed.anchor + "': choose one";
  } else {
    int tied = 1;
    // A tie needs a real rival: close in score and at least a fifth of the best one's size in
    // voxels (a few voxels of a confused detection are not a second object). Size, not
    // observed points: points grow with how close the scan passed, not with the object.
    while (tied < static_cast<int>(cands.size()) && cands.front().score - cands[tied].score <= o.ambiguity_margin &&
           cands[tied].voxels * 5 >= cands.front().voxels)
      ++tied;
    result.status = tied > 1 ? QueryStatus::ambiguous : QueryStatus::found;
    if (tied > 1)
      result.reason = std::to_string(tied) + " distinct objects match '" +
                      (result.parsed.color.empty() ? "" : result.parsed.color + " ") + result.parsed.object +
                      "' about equally well: choose one";
  }
  if (!room_note.empty()) result.reason += result.reason.empty() ? room_note.substr(1) : room_note;
  if (cands.size() > static_cast<std::size_t>(o.k)) cands.resize(static_cast<std::size_t>(o.k));
  result.candidates = std::move(cands);
  return result;
}

}  // namespace okrobot::query
