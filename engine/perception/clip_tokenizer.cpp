#include "engine/perception/clip_tokenizer.h"

#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "engine/core/error.h"

namespace okrobot::perception {

namespace {

constexpr const char* kField = "perception.model_dir";
constexpr const char* kEndOfWord = "</w>";

[[noreturn]] void bad(const std::filesystem::path& file, const std::string& why) {
  throw Error(Code::invalid_config, "tokenizer file " + file.string() + ": " + why, kField);
}

std::string readFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) bad(path, "cannot be read (missing?)");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void appendUtf8(std::string& out, std::uint32_t cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xc0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3f));
  } else {
    out += static_cast<char>(0xe0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3f));
    out += static_cast<char>(0x80 | (cp & 0x3f));
  }
}

// GPT-2's table: printable Latin-1 bytes ('!'..'~', 0xa1..0xac, 0xae..0xff) stand for themselves;
// the other 68 bytes, in increasing order, become U+0100, U+0101, ... so that every byte has a
// visible, non-space symbol.
std::vector<std::string> byteSymbols() {
  std::vector<std::string> symbols(256);
  auto printable = [](int b) { return (b >= 0x21 && b <= 0x7e) || (b >= 0xa1 && b <= 0xac) || (b >= 0xae && b <= 0xff); };
  std::uint32_t next = 256;
  for (int b = 0; b < 256; ++b) appendUtf8(symbols[b], printable(b) ? static_cast<std::uint32_t>(b) : next++);
  return symbols;
}

bool isSpace(unsigned char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v'; }
bool isDigit(unsigned char c) { return c >= '0' && c <= '9'; }
bool isLetter(unsigned char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c >= 0x80; }

}  // namespace

ClipTokenizer::ClipTokenizer(const std::filesystem::path& vocab_json, const std::filesystem::path& merges_txt,
                             ClipTokenizerOptions options)
    : byte_symbol_(byteSymbols()), options_(std::move(options)) {
  if (options_.max_length < 2 || options_.max_length > 4096) bad(vocab_json, "max_length must be 2..4096");
  nlohmann::json vocab;
  try {
    vocab = nlohmann::json::parse(readFile(vocab_json));
  } catch (const nlohmann::json::exception& e) {
    bad(vocab_json, std::string("not JSON: ") + e.what());
  }
  if (!vocab.is_object() || vocab.empty()) bad(vocab_json, "not a JSON object of token -> id");
  for (const auto& [token, id] : vocab.items()) {
    if (!id.is_number_integer()) bad(vocab_json, "the id of '" + token + "' is not an integer");
    vocab_.emplace(token, id.get<std::int64_t>());
  }
  for (const auto& s : byte_symbol_)
    if (!vocab_.count(s) || !vocab_.count(s + kEndOfWord)) bad(vocab_json, "a byte symbol is missing: '" + s + "'");
  const auto bos = vocab_.find(options_.bos_token), eos = vocab_.find(options_.eos_token);
  if (bos == vocab_.end()) bad(vocab_json, "no start token " + options_.bos_token);
  if (eos == vocab_.end()) bad(vocab_json, "no end token " + options_.eos_token);
  bos_id_ = bos->second;
  eos_id_ = eos->second;

  // Like Hugging Face's CLIPTokenizer, use only as many merges as the vocabulary has merged tokens
  // (vocab = 256 bytes + 256 bytes with </w> + merges + 2 special tokens): CLIP's original merge
  // list is longer than its vocabulary.
  const std::size_t max_merges = vocab_.size() > 514 ? vocab_.size() - 514 : 0;
  std::istringstream lines(readFile(merges_txt));
  std::string line;
  int rank = 0;
  bool first = true;
  while (std::getline(lines, line) && static_cast<std::size_t>(rank) < max_merges) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (first && line.rfind("#version", 0) == 0) {
      first = false;
      continue;
    }
    first = false;
    if (line.empty()) continue;
    const auto space = line.find(' ');
    if (space == std::string::npos || space == 0 || space + 1 == line.size() ||
        line.find(' ', space + 1) != std::string::npos)
      bad(merges_txt, "line '" + line + "' is not two symbols separated by one space");
    std::string a = line.substr(0, space), b = line.substr(space + 1);
    if (!vocab_.count(a + b)) bad(merges_txt, "merge '" + line + "' makes '" + a + b + "', which vocab.json lacks");
    merge_rank_.emplace(std::make_pair(std::move(a), std::move(b)), rank++);
  }
}

std::vector<std::string> ClipTokenizer::splitWords(std::string_view text) {
  // Lower-cased copy (ASCII).
  std::string s(text);
  for (char& c : s)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  std::vector<std::string> words;
  std::size_t i = 0;
  const std::size_t n = s.size();
  auto at = [&](std::size_t k) { return static_cast<unsigned char>(s[k]); };
  while (i < n) {
    const unsigned char c = at(i);
    if (isSpace(c)) {
      ++i;
      continue;
    }
    // The alternatives of CLIP's pattern, in its order.
    bool matched = false;
    for (const char* special : {"<|startoftext|>", "<|endoftext|>"}) {
      const std::string_view sp(special);
      if (s.compare(i, sp.size(), sp) == 0) {
        words.emplace_back(sp);
        i += sp.size();
        matched = true;
        break;
      }
    }
    if (matched) continue;
    if (c == '\'') {
      for (const char* suffix : {"s", "t", "re", "ve", "m", "ll", "d"}) {
        const std::string_view suf(suffix);
        if (s.compare(i + 1, suf.size(), suf) == 0) {
          words.push_back("'" + std::string(suf));
          i += 1 + suf.size();
          matched = true;
          break;
        }
      }
      if (matched) continue;
    }
    std::size_t j = i + 1;
    if (isLetter(c)) {
      while (j < n && isLetter(at(j))) ++j;
    } else if (isDigit(c)) {
      // one digit per word
    } else {
      while (j < n && !isSpace(at(j)) && !isLetter(at(j)) && !isDigit(at(j))) ++j;
    }
    words.push_back(s.substr(i, j - i));
    i = j;
  }
  return words;
}

std::vector<std::string> ClipTokenizer::bpe(std::string_view word) const {
  // Split the mapped word into its UTF-8 symbols.
  std::vector<std::string> parts;
  for (std::size_t i = 0; i < word.size();) {
    const auto c = static_cast<unsigned char>(word[i]);
    const std::size_t len = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xe ? 3 : 4;
    parts.emplace_back(word.substr(i, len));
    i += len;
  }
  if (parts.empty()) return parts;
  parts.back() += kEndOfWord;
  while (parts.size() > 1) {
    // The adjacent pair with the lowest merge rank.
    int best = std::numeric_limits<int>::max();
    std::size_t best_at = 0;
    for (std::size_t k = 0; k + 1 < parts.size(); ++k) {
      const auto it = merge_rank_.find({parts[k], parts[k + 1]});
      if (it != merge_rank_.end() && it->second < best) {
        best = it->second;
        best_at = k;
      }
    }
    if (best == std::numeric_limits<int>::max()) break;
    const std::string first = parts[best_at], second = parts[best_at + 1];
    // Merge every occurrence of that pair, left to right.
    std::vector<std::string> merged;
    for (std::size_t k = 0; k < parts.size();) {
      if (k + 1 < parts.size() && parts[k] == first && parts[k + 1] == second) {
        merged.push_back(first + second);
        k += 2;
      } else {
        merged.push_back(parts[k]);
        ++k;
      }
    }
    parts = std::move(merged);
  }
  return parts;
}

std::vector<std::int64_t> ClipTokenizer::tokenize(std::string_view text) const {
  std::vector<std::int64_t> ids{bos_id_};
  const std::size_t max_pieces = static_cast<std::size_t>(options_.max_length) - 2;
  for (const std::string& word : splitWords(text)) {
    if (ids.size() - 1 >= max_pieces) break;
    if (word == options_.bos_token || word == options_.eos_token) {
      ids.push_back(vocab_.at(word));
      continue;
    }
    std::string mapped;
    for (const char ch : word) mapped += byte_symbol_[static_cast<unsigned char>(ch)];
    for (const std::string& piece : bpe(mapped)) {
      if (ids.size() - 1 >= max_pieces) break;
      ids.push_back(vocab_.at(piece));  // present: the constructor checked bytes and merges
    }
  }
  ids.push_back(eos_id_);
  return ids;
}

TokenizedBatch ClipTokenizer::encode(const std::vector<std::string>& texts) const {
  TokenizedBatch batch;
  batch.rows = static_cast<int>(texts.size());
  batch.max_length = options_.max_length;
  const std::size_t L = static_cast<std::size_t>(options_.max_length);
  batch.input_ids.assign(texts.size() * L, options_.pad_token_id);
  batch.attention_mask.assign(texts.size() * L, 0);
  for (std::size_t r = 0; r < texts.size(); ++r) {
    const auto ids = tokenize(texts[r]);
    for (std::size_t k = 0; k < ids.size(); ++k) {
      batch.input_ids[r * L + k] = ids[k];
      batch.attention_mask[r * L + k] = 1;
    }
  }
  return batch;
}

}  // namespace okrobot::perception
