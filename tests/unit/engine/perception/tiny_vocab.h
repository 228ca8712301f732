#pragma once
// A tiny CLIP-layout vocabulary for tokenizer tests (the same one make_tiny_models.py writes):
// ids 0..255 the 256 byte symbols in CLIP's order (printable bytes '!'..'~', 0xa1..0xac,
// 0xae..0xff first, then the other 68 bytes as U+0100...), 256..511 the same with "</w>",
// then 8 merges (512..519), then <|startoftext|> 520 and <|endoftext|> 521.
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace okrobot::perception::testing {

inline std::string utf8(unsigned cp) {
  std::string s;
  if (cp < 0x80) {
    s += static_cast<char>(cp);
  } else {
    s += static_cast<char>(0xc0 | (cp >> 6));
    s += static_cast<char>(0x80 | (cp & 0x3f));
  }
  return s;
}

inline const std::vector<std::pair<std::string, std::string>>& tinyMerges() {
  static const std::vector<std::pair<std::string, std::string>> m = {
      {"o", "f</w>"}, {"p", "h"}, {"o", "t"}, {"ph", "ot"}, {"phot", "o</w>"}, {"m", "u"}, {"mu", "g</w>"}, {"t", "v</w>"}};
  return m;
}

/// Writes vocab.json and merges.txt into `dir`.
inline void writeTinyVocab(const std::filesystem::path& dir) {
  std::vector<std::string> base;
  std::vector<bool> printable(256, false);
  for (unsigned b = 0x21; b <= 0x7e; ++b) printable[b] = true;
  for (unsigned b = 0xa1; b <= 0xac; ++b) printable[b] = true;
  for (unsigned b = 0xae; b <= 0xff; ++b) printable[b] = true;
  for (unsigned b = 0; b < 256; ++b)
    if (printable[b]) base.push_back(utf8(b));
  unsigned extra = 0;
  for (unsigned b = 0; b < 256; ++b)
    if (!printable[b]) base.push_back(utf8(256 + extra++));
  nlohmann::json vocab = nlohmann::json::object();
  int id = 0;
  for (const auto& s : base) vocab[s] = id++;
  for (const auto& s : base) vocab[s + "</w>"] = id++;
  for (const auto& [a, b] : tinyMerges()) vocab[a + b] = id++;
  vocab["<|startoftext|>"] = id++;
  vocab["<|endoftext|>"] = id++;
  std::ofstream(dir / "vocab.json") << vocab.dump();
  std::ofstream merges(dir / "merges.txt");
  merges << "#version: 0.2\n";
  for (const auto& [a, b] : tinyMerges()) merges << a << ' ' << b << '\n';
}

}  // namespace okrobot::perception::testing
