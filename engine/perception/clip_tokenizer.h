#pragma once
/// CLIP's byte-level BPE tokenizer (what OWL-ViT's and CLIP's text encoders read), written from its
/// published behaviour: lower-case the text, split it into words, contractions, single digits and
/// runs of other symbols, map each UTF-8 byte to a printable character (GPT-2's bytes-to-unicode
/// table), mark the last character of each word with "</w>", merge pairs by rank from merges.txt,
/// look the pieces up in vocab.json, wrap in <|startoftext|> ... <|endoftext|>, truncate and pad.

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

namespace okrobot::perception {

/// What the tokenizer needs besides its vocabulary (from preprocess.json, written by the export
/// script from the Hugging Face tokenizer's own config).
struct ClipTokenizerOptions {
  int max_length = 16;          ///< output length: truncate (keeping <|endoftext|>) and pad to this
  std::int64_t pad_token_id = 0;  ///< id written after the end token (OWL-ViT's tokenizer pads with "!", id 0)
  std::string bos_token = "<|startoftext|>";  ///< start token (must be in vocab.json)
  std::string eos_token = "<|endoftext|>";    ///< end token (must be in vocab.json)
};

/// Token ids of a batch of texts, each exactly max_length long.
struct TokenizedBatch {
  std::vector<std::int64_t> input_ids;       ///< texts x max_length, row-major
  std::vector<std::int64_t> attention_mask;  ///< 1 for real tokens (start and end included), 0 for padding
  int rows = 0;        ///< number of texts
  int max_length = 0;  ///< ids per text
};

/// A loaded tokenizer. Immutable after construction, so encode() is thread-safe.
///
/// Differences from Hugging Face's CLIPTokenizer, which only matter for unusual text: ftfy's text
/// repair is not done; lower-casing is ASCII only; every non-ASCII code point counts as a letter
/// (Python's \p{L}) — non-ASCII punctuation would be split differently. Household labels are ASCII.
class ClipTokenizer {
 public:
  /// Loads `vocab_json` (token -> id) and `merges_txt` (one "a b" pair per line, first line
  /// "#version..." skipped; rank = line order). Throws Error(Code::invalid_config, field
  /// "perception.model_dir") naming the file when one is missing or malformed, or when the
  /// vocabulary lacks a byte symbol, the start or the end token.
  ClipTokenizer(const std::filesystem::path& vocab_json, const std::filesystem::path& merges_txt,
                ClipTokenizerOptions options);

  /// Token ids of one text: start, the BPE pieces of the text, end (no padding). At most
  /// max_length ids: the pieces are truncated to max_length - 2.
  std::vector<std::int64_t> tokenize(std::string_view text) const;
  /// Each text tokenized and padded with pad_token_id to max_length.
  TokenizedBatch encode(const std::vector<std::string>& texts) const;

  /// The BPE pieces of one pre-split word (bytes already mapped, "</w>" on the last one); exposed
  /// for tests.
  std::vector<std::string> bpe(std::string_view word) const;
  /// The words CLIP's pattern splits lower-cased `text` into (exposed for tests).
  static std::vector<std::string> splitWords(std::string_view text);

  /// The options it was built with.
  const ClipTokenizerOptions& options() const noexcept { return options_; }
  /// Entries of vocab.json.
  std::size_t vocabSize() const noexcept { return vocab_.size(); }

 private:
  std::unordered_map<std::string, std::int64_t> vocab_;
  std::map<std::pair<std::string, std::string>, int> merge_rank_;
  std::vector<std::string> byte_symbol_;  ///< byte -> its printable UTF-8 symbol
  ClipTokenizerOptions options_;
  std::int64_t bos_id_ = 0, eos_id_ = 0;
};

}  // namespace okrobot::perception
