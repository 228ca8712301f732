#pragma once
/// Text -> ranked object candidates over a VoxelMap (REFERENCE.md section 1 step 4): similarity
/// of every voxel embedding to the text embedding, voxels above a floor grouped into connected
/// candidates, colour words scored against measured colour, relations ("A on B") resolved as the
/// method does, and honest answers: not_found under a threshold, ambiguous when several distinct
/// candidates score alike.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "engine/mapping/voxel_map.h"
#include "engine/perception/perception.h"

namespace okrobot::query {

/// How two parts of a query relate.
enum class Relation { none, on, in, near, from, next_to };
/// "on", "in", "near", "from", "next_to" ("" for none).
const char* relationName(Relation relation);

/// A query split into its parts: "the red mug on the kitchen table" -> object "mug", colour
/// "red", relation on, anchor "kitchen table".
struct ParsedQuery {
  std::string object;        ///< the thing asked for, without articles and colour words
  std::string color;         ///< a colour word of colorWords(), or ""
  Relation relation = Relation::none;
  std::string anchor;        ///< the other thing, for relations
  std::string anchor_color;
  /// A room named as a place, not a thing: the leading room word of an object phrase that matched
  /// nothing as a whole ("kitchen sink" -> object "sink", room "kitchen"; set by runQuery), or a
  /// room as the anchor ("the mug in the kitchen": relation dropped, room "kitchen"; set by
  /// parseQuery). Maps know no rooms, so it narrows nothing; answers say it was not used.
  std::string room;
};

/// Parse free text (lower-cased, articles and "pick up"/"find"-style verbs dropped). Never throws;
/// an empty object means nothing to look for.
ParsedQuery parseQuery(std::string_view text);

/// Query knobs.
struct QueryOptions {
  int k = 5;                       ///< candidates returned, 1..50
  /// Candidate similarity (weighted mean over its voxels) under which it does not count as
  /// found; <= 0: the encoder's default (defaultFoundSimilarity). Voxels join candidates from
  /// min(this, defaultMinSimilarity) up.
  float min_similarity = 0;
  /// Candidates whose scores lie within this of the best are "ambiguous" together.
  float ambiguity_margin = 0.15f;
  int top_object = 10;             ///< relations: candidates of A considered (method: top-10)
  int top_anchor = 50;             ///< relations: voxels of B considered (method: top-50)
  /// Relations: an A farther than this from every B (metres, relationDistance) is not "on", "in"
  /// or "from" it, and not "near" or "next to" it: the query is then not found, not answered
  /// with an A across the house (the apple in a bowl 4.7 m from the dresser, for "the apple on
  /// the dresser" when the map holds too little of the one on it).
  float max_on_distance = 0.5f;
  float max_near_distance = 1.5f;
  double color_weight = 0.5;       ///< score bonus of a perfect colour match
  int min_points = 20;             ///< candidates with fewer observed points are dropped (noise)
  /// Detection support, relative to the map's typical: a voxel's detection rate is its detection
  /// weight over its observed points (how often the detector covered it when the scan saw it).
  /// Voxels, and candidates as a whole, whose rate is under this fraction of the map's typical
  /// rate (weight-weighted mean over all voxels) are left out: wall and table patches that
  /// dilated masks reached in a few of many views, not objects. 0 keeps everything; 0..1.
  float min_relative_support = 0.25f;
};

/// The similarity under which a voxel or a detection is not the text at all, for an encoder, by
/// its model id: lexical-ngram (labels backend) 0.6, OWL-ViT/CLIP class embeddings 0.2, else 0.25.
float defaultMinSimilarity(const perception::BackendInfo& info);

/// The similarity an object candidate needs to count as found: lexical-ngram 0.72 (with that
/// encoder a text scores 1 with itself and at most ~0.69 with a text that differs by a whole
/// word: "can" vs "trash can", "box" vs "small box"), else defaultMinSimilarity (CLIP-family
/// similarities have no such gap).
float defaultFoundSimilarity(const perception::BackendInfo& info);

/// One object the text may mean, in the map frame.
struct Candidate {
  Eigen::Vector3f center = Eigen::Vector3f::Zero();  ///< weighted mean of its voxels, metres
  Eigen::Vector3f min = Eigen::Vector3f::Zero();     ///< bounds of its voxels
  Eigen::Vector3f max = Eigen::Vector3f::Zero();
  float score = 0;          ///< ranking score: similarity (+ colour bonus) (+ relation)
  float similarity = 0;     ///< weighted mean similarity of its voxels to the text
  float color_match = -1;   ///< 0..1 when the query named a colour, else -1
  std::array<std::uint8_t, 3> rgb{0, 0, 0};  ///< its mean measured colour
  /// Detection support: its voxels' detection weight over their observed points, relative to
  /// the map's typical rate (about 1 for an object the detector saw as usual; near 0 for a wall
  /// patch that a dilated mask reached in a few of its many views).
  float support = 0;
  int voxels = 0;
  std::uint32_t points = 0;
  mapping::BestView best;   ///< the frame and box that saw it best (thumbnails)
  /// Relations: distance from this candidate to the anchor's nearest voxel, metres (else -1).
  float anchor_distance = -1;
};

/// The answer.
enum class QueryStatus { found, ambiguous, not_found };
const char* statusName(QueryStatus status);

struct QueryResult {
  QueryStatus status = QueryStatus::not_found;
  ParsedQuery parsed;
  std::vector<Candidate> candidates;  ///< best first, at most k (ambiguous: all the tied ones first)
  std::optional<Candidate> anchor;    ///< relations: the anchor used
  float best_similarity = 0;          ///< the highest voxel similarity seen (also when not found)
  float threshold = 0;                ///< the min_similarity used
  std::string reason;                 ///< words for people: why not found / ambiguous
};

/// Answer `text` over `map` with `encoder`. Throws Error(Code::invalid_argument) for empty text
/// or bad options, Error(Code::conflict) when the map has no embeddings (a geometry-only map).
/// Thread-safe (the map and encoder are only read).
QueryResult runQuery(const mapping::VoxelMap& map, const perception::TextEncoder& encoder, std::string_view text,
                     const QueryOptions& options = {});

}  // namespace okrobot::query
