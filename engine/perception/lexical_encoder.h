#pragma once
/// The labels backend's text encoder: a deterministic, model-free embedding of text built from
/// hashed word and character n-grams. It knows no semantics ("cup" and "mug" share nothing); it
/// makes texts that share words or spellings close, which is what a ground-truth benchmark needs.

#include <string_view>
#include <vector>

#include "engine/perception/perception.h"

namespace okrobot::perception {

/// Hashed n-gram text encoder ("lexical-ngram-v1"). Features of a text, after lower-casing ASCII
/// letters and splitting into words at every character that is not a letter or digit (bytes >= 0x80
/// count as letters, so UTF-8 words stay whole):
///   - each word (weight 1),
///   - each pair of consecutive words (weight 0.5),
///   - each character trigram of "^word$" (weight 0.5 / number of trigrams of that word).
/// Each feature is hashed (FNV-1a, 64 bit) to one of kDim slots with a hash-chosen sign; the sum
/// is L2-normalised. A text without words encodes to all zeros (similarity 0 with everything).
/// Stateless and thread-safe.
class LexicalEncoder final : public TextEncoder {
 public:
  /// Embedding dimension.
  static constexpr int kDim = 256;
  /// BackendInfo::model_id of this encoder; part of every map built with it.
  static constexpr const char* kModelId = "lexical-ngram-v1";

  /// kDim floats, L2-normalised (all zeros for a text without words).
  std::vector<float> encode(std::string_view text) const override;
  /// backend "labels", model_id kModelId, embedding_dim kDim, semantic true.
  BackendInfo info() const override;
};

}  // namespace okrobot::perception
