#include "engine/core/error.h"

#include <gtest/gtest.h>

#include <set>
#include <string>

namespace okrobot {
namespace {

TEST(ErrorCodes, EveryCodeHasNameStatusAndTitle) {
  std::set<std::string_view> names;
  ASSERT_EQ(codeTable().size(), kCodeCount);
  for (std::size_t i = 0; i < kCodeCount; ++i) {
    const CodeInfo& info = codeTable()[i];
    const auto code = static_cast<Code>(i);
    EXPECT_EQ(info.code, code) << i;
    EXPECT_FALSE(codeName(code).empty()) << i;
    EXPECT_EQ(codeName(code), info.name);
    EXPECT_TRUE(names.insert(codeName(code)).second) << "duplicate name " << codeName(code);
    EXPECT_EQ(codeName(code).find_first_not_of("abcdefghijklmnopqrstuvwxyz_"), std::string_view::npos)
        << codeName(code) << " is not snake_case";
    const int status = httpStatusFor(code);
    EXPECT_GE(status, 400) << codeName(code);
    EXPECT_LT(status, 600) << codeName(code);
    EXPECT_FALSE(titleFor(code).empty()) << codeName(code);
  }
}

TEST(ErrorCodes, KnownMappingsStayStable) {
  // These reach clients (problem+json) and job rows: changing one is an API change.
  EXPECT_EQ(codeName(Code::invalid_argument), "invalid_argument");
  EXPECT_EQ(httpStatusFor(Code::not_found), 404);
  EXPECT_EQ(httpStatusFor(Code::unauthorized), 401);
  EXPECT_EQ(httpStatusFor(Code::payload_too_large), 413);
  EXPECT_EQ(httpStatusFor(Code::not_implemented), 501);
  EXPECT_EQ(httpStatusFor(Code::conflict), 409);
  EXPECT_EQ(httpStatusFor(Code::canceled), 409);
  EXPECT_EQ(httpStatusFor(Code::overloaded), 503);
  EXPECT_EQ(httpStatusFor(Code::timeout), 504);
  EXPECT_EQ(titleFor(Code::invalid_argument), "Bad Request");
  EXPECT_EQ(titleFor(Code::corrupt_input), "Unprocessable Content");
}

TEST(ErrorCodes, OutOfRangeValueReadsAsInternal) {
  const auto bogus = static_cast<Code>(kCodeCount + 5);
  EXPECT_EQ(codeName(bogus), "internal");
  EXPECT_EQ(httpStatusFor(bogus), 500);
}

TEST(ErrorCodes, ErrorCarriesCodeAndField) {
  const Error e(Code::invalid_config, "bad key", "engine.threads");
  EXPECT_EQ(e.code(), Code::invalid_config);
  EXPECT_EQ(e.field(), "engine.threads");
  EXPECT_STREQ(e.what(), "bad key");
}

}  // namespace
}  // namespace okrobot
