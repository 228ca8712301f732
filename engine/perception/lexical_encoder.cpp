#include "engine/perception/lexical_encoder.h"

#include <cmath>
#include <cstdint>
#include <string>

namespace okrobot::perception {

namespace {

std::uint64_t fnv1a(std::string_view bytes) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const char c : bytes) {
    h ^= static_cast<std::uint8_t>(c);
    h *= 0x100000001b3ull;
  }
  return h;
}

bool isWordByte(unsigned char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c >= 0x80;
}

std::vector<std::string> words(std::string_view text) {
  std::vector<std::string> out;
  std::string word;
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    if (isWordByte(c)) {
      word += (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : ch;
    } else if (!word.empty()) {
      out.push_back(std::move(word));
      word.clear();
    }
  }
  if (!word.empty()) out.push_back(std::move(word));
  return out;
}

// The feature kind is part of the hashed text so that the word "mug" and the trigram "mug" land
// in different slots.
void add(std::vector<double>& v, std::string_view kind, std::string_view feature, double weight) {
  std::string key(kind);
  key += feature;
  const std::uint64_t h = fnv1a(key);
  const std::size_t slot = static_cast<std::size_t>(h % v.size());
  v[slot] += (h >> 63) ? -weight : weight;
}

}  // namespace

std::vector<float> LexicalEncoder::encode(std::string_view text) const {
  std::vector<double> v(kDim, 0.0);
  const std::vector<std::string> ws = words(text);
  for (std::size_t i = 0; i < ws.size(); ++i) {
    add(v, "w:", ws[i], 1.0);
    if (i + 1 < ws.size()) add(v, "b:", ws[i] + " " + ws[i + 1], 0.5);
    const std::string padded = "^" + ws[i] + "$";
    const std::size_t trigrams = padded.size() - 2;  // padded has >= 3 bytes
    for (std::size_t k = 0; k + 3 <= padded.size(); ++k)
      add(v, "c:", std::string_view(padded).substr(k, 3), 0.5 / static_cast<double>(trigrams));
  }
  double norm2 = 0.0;
  for (const double x : v) norm2 += x * x;
  std::vector<float> out(kDim, 0.0f);
  if (norm2 > 0.0) {
    const double inv = 1.0 / std::sqrt(norm2);
    for (int i = 0; i < kDim; ++i) out[i] = static_cast<float>(v[i] * inv);
  }
  return out;
}

BackendInfo LexicalEncoder::info() const { return {"labels", kModelId, kDim, true}; }

}  // namespace okrobot::perception
