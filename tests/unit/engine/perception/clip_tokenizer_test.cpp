// The CLIP BPE tokenizer against token ids worked out by hand from the tiny vocabulary (tiny_vocab.h).
#include <gtest/gtest.h>
#include <unistd.h>

#include "engine/core/error.h"
#include "engine/perception/clip_tokenizer.h"
#include "tiny_vocab.h"

namespace okrobot::perception {
namespace {

class ClipTokenizerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("okrobot_tok_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    testing::writeTinyVocab(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  ClipTokenizer make(int max_length = 16) const {
    ClipTokenizerOptions o;
    o.max_length = max_length;
    o.pad_token_id = 0;
    return ClipTokenizer(dir_ / "vocab.json", dir_ / "merges.txt", o);
  }
  std::filesystem::path dir_;
};

// Ids by hand: byte symbols '!'..'~' are ids 0..93 (so 'a' = 97 - 33 = 64, 'o' = 78), + 256 with
// "</w>"; merges 512 "of</w>", 513 "ph", 514 "ot", 515 "phot", 516 "photo</w>", 517 "mu",
// 518 "mug</w>", 519 "tv</w>"; start 520, end 521.
TEST_F(ClipTokenizerTest, HandCheckedIds) {
  const ClipTokenizer t = make();
  // "a" -> a</w> = 64 + 256 = 320. "photo": p h o t o</w> -> ph (rank 1) -> ph ot (rank 2) ->
  // phot (rank 3) -> photo</w> (rank 4) = 516. "of" -> of</w> 512. "mug" -> mu, then mug</w> 518.
  EXPECT_EQ(t.tokenize("a photo of mug"), (std::vector<std::int64_t>{520, 320, 516, 512, 518, 521}));
  // Lower-cased; '#' (byte 35 -> id 2) + </w> = 258; digits are single words: '2' (id 17) -> 273;
  // '!' (id 0) -> 256.
  EXPECT_EQ(t.tokenize("Mug #2!"), (std::vector<std::int64_t>{520, 518, 258, 273, 256, 521}));
  // Contraction "'s": "'" (byte 39 -> id 6), "s</w>" (115 - 33 + 256 = 338).
  EXPECT_EQ(t.tokenize("mug's"), (std::vector<std::int64_t>{520, 518, 6, 338, 521}));
  // "photophoto": merges apply to every occurrence: phot o photo</w> -> 515, 'o' = 78, 516.
  EXPECT_EQ(t.tokenize("photophoto"), (std::vector<std::int64_t>{520, 515, 78, 516, 521}));
  // "tv" -> t v</w> -> tv</w> 519; extra spaces do not matter.
  EXPECT_EQ(t.tokenize("  TV  "), (std::vector<std::int64_t>{520, 519, 521}));
  // UTF-8: "café" is one word; c 66, a 64, f 69, then bytes 0xc3 (0xae..0xff: 106 + 0xc3 - 0xae =
  // 127) and 0xa9 (0xa1..0xac: 94 + 8 = 102, last: 358).
  EXPECT_EQ(t.tokenize("caf\xc3\xa9"), (std::vector<std::int64_t>{520, 66, 64, 69, 127, 358, 521}));
  // A control byte (0x01) is the second non-printable byte: U+0101 = id 188 + 1 = 189, 445 with </w>.
  EXPECT_EQ(t.tokenize("\x01"), (std::vector<std::int64_t>{520, 445, 521}));
}

TEST_F(ClipTokenizerTest, SplitsLikeClipsPattern) {
  EXPECT_EQ(ClipTokenizer::splitWords("A photo, of 12 mugs'll!!"),
            (std::vector<std::string>{"a", "photo", ",", "of", "1", "2", "mugs", "'ll", "!!"}));
  EXPECT_EQ(ClipTokenizer::splitWords("x<|endoftext|>y"), (std::vector<std::string>{"x", "<|endoftext|>", "y"}));
}

TEST_F(ClipTokenizerTest, PadsAndTruncatesToMaxLength) {
  const ClipTokenizer t = make(6);
  const TokenizedBatch b = t.encode({"mug", "a photo of a photo of mug"});
  ASSERT_EQ(b.rows, 2);
  ASSERT_EQ(b.max_length, 6);
  EXPECT_EQ(b.input_ids, (std::vector<std::int64_t>{520, 518, 521, 0, 0, 0,  //
                                                    520, 320, 516, 512, 320, 521}));
  EXPECT_EQ(b.attention_mask, (std::vector<std::int64_t>{1, 1, 1, 0, 0, 0, 1, 1, 1, 1, 1, 1}));
}

TEST_F(ClipTokenizerTest, BadFilesAreInvalidConfig) {
  auto expectBad = [&](const std::string& what) {
    try {
      make();
      ADD_FAILURE() << "accepted " << what;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), Code::invalid_config) << what;
      EXPECT_EQ(e.field(), "perception.model_dir") << what;
    }
  };
  { std::ofstream(dir_ / "merges.txt") << "#version: 0.2\nq z\n"; }
  expectBad("a merge whose result is not in the vocabulary");
  testing::writeTinyVocab(dir_);
  { std::ofstream(dir_ / "vocab.json") << "{\"a\": 1}"; }
  expectBad("a vocabulary without byte symbols");
  std::filesystem::remove(dir_ / "vocab.json");
  expectBad("a missing vocab.json");
}

}  // namespace
}  // namespace okrobot::perception
