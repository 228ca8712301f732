// A corpus of broken scans built at test time; each must be refused with a specific message.
#include <gmock/gmock.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "scan_test_helpers.h"

namespace okrobot::scan {
namespace {

using namespace okrobot::scan::testing;
using ::testing::HasSubstr;

class Broken : public ::testing::Test {
 protected:
  void SetUp() override {
    SynthScanSpec spec;
    spec.frames = 3;
    spec.options.encoding = LzfseEncoding::stored;
    good_ = dir_ / "good.r3d";
    writeSynthScan(good_, spec);
    meta_ = nlohmann::json::parse(textOf(readZip(good_).bytes.at("metadata")));
  }

  /// good.r3d with its metadata replaced by `text`.
  std::filesystem::path withMetadataText(const std::string& text) {
    const auto out = dir_ / ("case" + std::to_string(++cases_) + ".r3d");
    rewriteZip(good_, out, [&](const std::string& name, const std::vector<std::uint8_t>& b)
                   -> std::optional<std::vector<std::uint8_t>> {
      return name == "metadata" ? bytesOf(text) : b;
    });
    return out;
  }

  std::filesystem::path withMetadata(const std::function<void(nlohmann::json&)>& edit) {
    nlohmann::json m = meta_;
    edit(m);
    return withMetadataText(m.dump());
  }

  /// good.r3d without `drop` and/or with `replace` -> bytes, plus `extra` entries.
  std::filesystem::path withEntries(
      const std::string& drop, const std::map<std::string, std::vector<std::uint8_t>>& replace = {},
      const std::vector<std::pair<std::string, std::vector<std::uint8_t>>>& extra = {}) {
    const auto out = dir_ / ("case" + std::to_string(++cases_) + ".r3d");
    rewriteZip(
        good_, out,
        [&](const std::string& name, const std::vector<std::uint8_t>& b)
            -> std::optional<std::vector<std::uint8_t>> {
          if (name == drop) return std::nullopt;
          if (const auto it = replace.find(name); it != replace.end()) return it->second;
          return b;
        },
        extra);
    return out;
  }

  static void expectError(const std::optional<Error>& e, Code code, const std::string& message_part,
                          const std::string& field) {
    ASSERT_TRUE(e.has_value()) << "accepted, but should be refused with: " << message_part;
    EXPECT_EQ(e->code(), code) << e->what();
    EXPECT_THAT(e->what(), HasSubstr(message_part));
    EXPECT_EQ(e->field(), field) << e->what();
  }

  TempDir dir_;
  std::filesystem::path good_;
  nlohmann::json meta_;
  int cases_ = 0;
};

TEST_F(Broken, GoodFileIsAccepted) { EXPECT_FALSE(scanError(good_, {}, 2).has_value()); }

TEST_F(Broken, NotAZip) {
  const auto path = dir_ / "text.r3d";
  std::ofstream(path) << "hello, not a zip";
  expectError(scanError(path), Code::corrupt_input, "is not a zip file", "");
  const auto fake = dir_ / "fake.r3d";
  std::ofstream(fake) << "PK\x03\x04 and then garbage that is not a zip archive at all";
  expectError(scanError(fake), Code::corrupt_input, "is not a zip file", "");
  expectError(scanError(dir_ / "missing.r3d"), Code::not_found, "no such scan", "");
}

TEST_F(Broken, NoMetadata) {
  expectError(scanError(withEntries("metadata")), Code::corrupt_input, "no metadata", "metadata");
}

TEST_F(Broken, BadJson) {
  expectError(scanError(withMetadataText("{\"w\": 96, \"h\": ")), Code::corrupt_input,
              "metadata is not valid JSON", "metadata");
  expectError(scanError(withMetadataText("[1, 2]")), Code::corrupt_input, "must be a JSON object",
              "metadata");
}

TEST_F(Broken, WrongKeyTypes) {
  expectError(scanError(withMetadata([](auto& m) { m["w"] = "96"; })), Code::corrupt_input,
              "key 'w' must be a positive integer, got string", "w");
  expectError(scanError(withMetadata([](auto& m) { m["h"] = 12.5; })), Code::corrupt_input,
              "key 'h' must be an integer", "h");
  expectError(scanError(withMetadata([](auto& m) { m["K"] = {1, 2, 3}; })), Code::corrupt_input,
              "key 'K' must have 9 numbers, has 3", "K");
  expectError(scanError(withMetadata([](auto& m) { m["poses"][1] = "identity"; })),
              Code::corrupt_input, "key 'poses[1]' must be an array of 7 numbers, got string",
              "poses[1]");
  expectError(scanError(withMetadata([](auto& m) { m["fps"] = nullptr; })), Code::corrupt_input,
              "key 'fps' must be a number, got null", "fps");
  expectError(scanError(withMetadata([](auto& m) { m["cameraType"] = 7; })), Code::corrupt_input,
              "key 'cameraType' must be 0 (FaceID) or 1 (LiDAR)", "cameraType");
  expectError(scanError(withMetadata([](auto& m) { m.erase("dh"); })), Code::corrupt_input,
              "key 'dh' is missing while its partner is present", "dh");
}

TEST_F(Broken, MissingKeys) {
  for (const std::string key : {"w", "h", "K", "poses", "fps"}) {
    SCOPED_TRACE(key);
    expectError(scanError(withMetadata([&](auto& m) { m.erase(key); })), Code::corrupt_input,
                "key '" + key + "' is missing", key);
  }
}

TEST_F(Broken, CountsMustMatchFrames) {
  expectError(scanError(withMetadata([](auto& m) { m["poses"].erase(2); })), Code::corrupt_input,
              "key 'poses' has 2 entries but the scan has 3 frames", "poses");
  expectError(scanError(withMetadata([](auto& m) { m["perFrameIntrinsicCoeffs"].push_back({1, 1, 1, 1}); })),
              Code::corrupt_input, "key 'perFrameIntrinsicCoeffs' has 4 entries but the scan has 3 frames",
              "perFrameIntrinsicCoeffs");
  expectError(scanError(withMetadata([](auto& m) { m["frameTimestamps"].erase(0); })),
              Code::corrupt_input, "key 'frameTimestamps' has 2 entries", "frameTimestamps");
}

TEST_F(Broken, NonFiniteOrDegenerateNumbers) {
  // JSON has no NaN literal: a writer that dumps NaN produces null; 1e999 overflows.
  const std::string k_key = "\"K\":[";
  std::string text = meta_.dump();
  const auto pos = text.find(k_key) + k_key.size();
  text = text.substr(0, pos) + "1e999" + text.substr(text.find(',', pos));
  expectError(scanError(withMetadataText(text)), Code::corrupt_input, "number overflow", "metadata");
  nlohmann::json m = meta_;
  m["poses"][0][4] = std::nan("");  // dumps as null
  expectError(scanError(withMetadataText(m.dump())), Code::corrupt_input,
              "key 'poses[0]' [4] must be a number, got null", "poses[0]");
  expectError(scanError(withMetadata([](auto& j) { j["poses"][1] = {0, 0, 0, 0, 1, 2, 3}; })),
              Code::corrupt_input, "key 'poses[1]' has a zero quaternion", "poses[1]");
  expectError(scanError(withMetadata([](auto& j) { j["K"][0] = -5; })), Code::corrupt_input,
              "positive focal lengths", "K");
}

TEST_F(Broken, DepthOfWrongSize) {
  const std::vector<float> small(10, 1.0f);
  const auto* raw = reinterpret_cast<const std::uint8_t*>(small.data());
  const auto path = withEntries(
      "", {{"rgbd/1.depth", lzfseEncode({raw, small.size() * 4}, LzfseEncoding::stored)}});
  EXPECT_FALSE(scanError(path).has_value()) << "checked per frame, not at open";
  expectError(scanError(path, {}, 1), Code::corrupt_input,
              "rgbd/1.depth: decodes to 40 bytes, expected 12288 = dw*dh*4", "rgbd/1.depth");
  const std::vector<float> big(48 * 64 + 1, 1.0f);
  const auto big_path = withEntries(
      "", {{"rgbd/2.depth",
            lzfseEncode({reinterpret_cast<const std::uint8_t*>(big.data()), big.size() * 4},
                        LzfseEncoding::stored)}});
  expectError(scanError(big_path, {}, 2), Code::corrupt_input,
              "rgbd/2.depth: decodes to more than the expected 12288", "rgbd/2.depth");
  expectError(scanError(withEntries("", {{"rgbd/0.depth", bytesOf("not lzfse at all")}}), {}, 0),
              Code::corrupt_input, "rgbd/0.depth: ", "rgbd/0.depth");
  std::vector<std::uint8_t> conf(48 * 64, 3);
  expectError(scanError(withEntries("", {{"rgbd/0.conf", lzfseEncode(conf, LzfseEncoding::stored)}}), {}, 0),
              Code::corrupt_input, "rgbd/0.conf: confidence value 3", "rgbd/0.conf");
}

TEST_F(Broken, UnsafeEntryNames) {
  expectError(scanError(withEntries("", {}, {{"/etc/evil", bytesOf("x")}})), Code::corrupt_input,
              "entry name '/etc/evil' is an absolute path", "/etc/evil");
  expectError(scanError(withEntries("", {}, {{"rgbd/../../evil", bytesOf("x")}})),
              Code::corrupt_input, "contains a '..' component", "rgbd/../../evil");
  expectError(scanError(withEntries("", {}, {{"..\\evil", bytesOf("x")}})), Code::corrupt_input,
              "contains a backslash", "..\\evil");
}

TEST_F(Broken, SizeLimitsAreCheckedBeforeInflating) {
  ScanLimits tight;
  tight.max_entry_bytes = 4096;  // the 48x64 depth entries declare 12 kB
  expectError(scanError(good_, tight), Code::payload_too_large,
              "declares 12300 uncompressed bytes, over the limit of 4096", "rgbd/0.depth");
  ScanLimits meta_limit;
  meta_limit.max_metadata_bytes = 100;
  const auto e = scanError(good_, meta_limit);
  ASSERT_TRUE(e);
  EXPECT_EQ(e->code(), Code::payload_too_large);
  EXPECT_EQ(e->field(), "metadata");
  ScanLimits total;
  total.max_total_bytes = 20000;
  const auto t = scanError(good_, total);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->code(), Code::payload_too_large);
  EXPECT_THAT(t->what(), HasSubstr("uncompressed bytes in all"));
}

TEST_F(Broken, ZipBombRatioIsRefused) {
  // 8 MiB of zeros deflates about 1000:1, far beyond any real scan entry.
  const auto path = withEntries("", {}, {{"okrobot/zeros.bin", std::vector<std::uint8_t>(8 << 20, 0)}});
  expectError(scanError(path), Code::corrupt_input, "refused as a zip bomb", "okrobot/zeros.bin");
}

TEST_F(Broken, FrameFilesMissingInTheMiddle) {
  expectError(scanError(withEntries("rgbd/1.jpg")), Code::corrupt_input,
              "frame 1 of 3: 'rgbd/1.jpg' is missing", "rgbd/1.jpg");
  expectError(scanError(withEntries("rgbd/1.depth")), Code::corrupt_input,
              "frame 1 of 3: 'rgbd/1.depth' is missing", "rgbd/1.depth");
  expectError(scanError(withEntries("rgbd/0.conf")), Code::corrupt_input,
              "frame 0 of 3: 'rgbd/0.conf' is missing", "rgbd/0.conf");
  // A gap: frames 0, 1, 2 and 5 -> 3 is missing.
  const auto zip = readZip(good_);
  expectError(scanError(withEntries("", {}, {{"rgbd/5.jpg", zip.bytes.at("rgbd/0.jpg")},
                                             {"rgbd/5.depth", zip.bytes.at("rgbd/0.depth")}})),
              Code::corrupt_input, "frame 3 of 6: 'rgbd/3.jpg' is missing", "rgbd/3.jpg");
}

TEST_F(Broken, NoFramesAtAll) {
  const auto path = dir_ / "meta_only.r3d";
  writeZip(path, {{"metadata", bytesOf(meta_.dump())}});
  expectError(scanError(path), Code::corrupt_input, "no frames", "rgbd/");
}

TEST_F(Broken, JpegMismatch) {
  expectError(scanError(withMetadata([](auto& m) { m["w"] = 100; })), Code::corrupt_input,
              "rgbd/0.jpg is 96x128 but the metadata says w x h = 100x128", "rgbd/0.jpg");
  expectError(scanError(withEntries("", {{"rgbd/0.jpg", bytesOf("not a jpeg")}})),
              Code::corrupt_input, "rgbd/0.jpg is not a JPEG", "rgbd/0.jpg");
  std::vector<std::uint8_t> truncated = readZip(good_).bytes.at("rgbd/1.jpg");
  truncated.resize(truncated.size() / 2);
  const auto cut = withEntries("", {{"rgbd/1.jpg", truncated}});
  EXPECT_FALSE(scanError(cut, {}, 0).has_value());
  expectError(scanError(cut, {}, 1), Code::corrupt_input, "rgbd/1.jpg: JPEG decode failed", "rgbd/1.jpg");
}

TEST_F(Broken, OldMetadataWithUnrecognisableDepthBuffer) {
  const std::vector<float> odd(37, 1.0f);  // prime: no image with the RGB aspect
  const auto path = withEntries(
      "", {{"rgbd/0.depth",
            lzfseEncode({reinterpret_cast<const std::uint8_t*>(odd.data()), odd.size() * 4},
                        LzfseEncoding::stored)},
           {"metadata", bytesOf([&] {
              nlohmann::json m = meta_;
              m.erase("dw");
              m.erase("dh");
              return m.dump();
            }())}});
  expectError(scanError(path), Code::corrupt_input, "metadata has no dw/dh and the 148-byte depth",
              "rgbd/0.depth");
}

}  // namespace
}  // namespace okrobot::scan
