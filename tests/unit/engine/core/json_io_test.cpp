#include "engine/core/json_io.h"

#include <gtest/gtest.h>

#include "engine/core/error.h"

namespace okrobot {
namespace {

TEST(JsonIo, DumpNeverThrowsOnInvalidUtf8) {
  const nlohmann::json value = {{"name", std::string("caf\xff\xfe")}};
  EXPECT_THROW((void)value.dump(), nlohmann::json::type_error);  // what used to kill the server
  const std::string text = dumpJson(value);
  EXPECT_TRUE(nlohmann::json::accept(text)) << text;
  EXPECT_NE(text.find("caf\xEF\xBF\xBD"), std::string::npos) << text;  // U+FFFD replacement
}

TEST(JsonIo, ParseRefusesDeepNestingWithoutRecursing) {
  const std::string deep = std::string(200000, '[') + std::string(200000, ']');
  try {
    (void)parseJsonBounded(deep, "body");
    FAIL() << "a 200k-deep array was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::invalid_argument);
    EXPECT_EQ(e.field(), "body");
    EXPECT_NE(std::string(e.what()).find("deeper than 64"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW((void)parseJsonBounded(std::string(64, '[') + std::string(64, ']'), "body"));
}

TEST(JsonIo, ParseRefusesSizeSyntaxAndChoosesTheCode) {
  EXPECT_THROW((void)parseJsonBounded(std::string(100, ' ') + "1", "x", {.max_bytes = 10}), Error);
  try {
    (void)parseJsonBounded("{not json", "metadata", {}, static_cast<int>(Code::corrupt_input));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::corrupt_input);
    EXPECT_EQ(e.field(), "metadata");
  }
  EXPECT_THROW((void)parseJsonBounded("\"\xff\"", "body"), Error);
  EXPECT_EQ(parseJsonBounded(R"({"a":[1,2]})", "body")["a"][1], 2);
}

TEST(JsonIo, Utf8Validation) {
  EXPECT_TRUE(validUtf8("plain"));
  EXPECT_TRUE(validUtf8("caf\xC3\xA9 \xF0\x9F\xA4\x96"));
  EXPECT_FALSE(validUtf8("\xff"));
  EXPECT_FALSE(validUtf8("\xC0\xAF"));          // overlong '/'
  EXPECT_FALSE(validUtf8("\xED\xA0\x80"));      // a surrogate
  EXPECT_FALSE(validUtf8("\xF4\x90\x80\x80"));  // above U+10FFFF
  EXPECT_FALSE(validUtf8("\xE2\x82"));          // truncated
}

TEST(JsonIo, QuoteInputTruncatesAndEscapes) {
  EXPECT_EQ(quoteInput("abc"), "'abc'");
  EXPECT_EQ(quoteInput("a\xff\n"), "'a\\xFF\\x0A'");
  const std::string quoted = quoteInput(std::string(1000, 'x'), 10);
  EXPECT_EQ(quoted, "'xxxxxxxxxx'... (1000 bytes)");
  EXPECT_TRUE(validUtf8(quoteInput("\xC3\xA9\xC3\xA9", 3)));  // never cuts a character in half
}

}  // namespace
}  // namespace okrobot
