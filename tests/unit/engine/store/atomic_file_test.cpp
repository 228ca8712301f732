#include "engine/store/atomic_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/core/error.h"
#include "engine/store/store.h"

namespace okrobot::store {
namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / newId("okrobot-atomic-test");
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::size_t entries(const fs::path& folder) {
    std::size_t n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(folder)) ++n;
    return n;
  }
  fs::path dir_;
};

TEST_F(AtomicFileTest, WritesCreatesFoldersAndReplacesWholeFiles) {
  const fs::path target = artefactDir(dir_, "maps", "map_1") / "voxels.bin";
  EXPECT_EQ(target, dir_ / "maps" / "map_1" / "voxels.bin");
  writeFileAtomically(target, "first version");
  EXPECT_EQ(slurp(target), "first version");
  writeFileAtomically(target, "v2");
  EXPECT_EQ(slurp(target), "v2");
  EXPECT_EQ(entries(target.parent_path()), 1u) << "no temporary file is left behind";
}

TEST_F(AtomicFileTest, UncommittedWriterLeavesTheOldFileAndNoTemp) {
  const fs::path target = dir_ / "grid.png";
  writeFileAtomically(target, "old");
  {
    AtomicFileWriter writer(target);
    writer.write(std::string(100000, 'x'));
    EXPECT_EQ(writer.size(), 100000u);
    EXPECT_EQ(slurp(target), "old") << "nothing is visible before commit";
    // destroyed without commit: as if the build failed or was canceled
  }
  EXPECT_EQ(slurp(target), "old");
  EXPECT_EQ(entries(dir_), 1u);
}

TEST_F(AtomicFileTest, StreamedChunksArriveInOrder) {
  const fs::path target = dir_ / "points.bin";
  AtomicFileWriter writer(target);
  std::string expected;
  for (int i = 0; i < 100; ++i) {
    const std::string chunk = std::to_string(i) + ";";
    writer.write(chunk);
    expected += chunk;
  }
  writer.commit();
  EXPECT_EQ(slurp(target), expected);
  EXPECT_THROW(writer.commit(), Error);
  EXPECT_THROW(writer.write("late"), Error);
}

TEST_F(AtomicFileTest, RefusesUnsafeNamesAndReportsIoErrors) {
  EXPECT_THROW(artefactDir(dir_, "maps", ".."), Error);
  EXPECT_THROW(artefactDir(dir_, "maps", "a/b"), Error);
  EXPECT_THROW(artefactDir(dir_, "", "map_1"), Error);
  writeFileAtomically(dir_ / "plain_file", "x");
  try {
    writeFileAtomically(dir_ / "plain_file" / "child", "y");  // parent is a file
    FAIL() << "expected io_error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), Code::io_error);
  }
}

TEST_F(AtomicFileTest, RemoveArtefactsDeletesTheEntityFolder) {
  writeFileAtomically(artefactDir(dir_, "maps", "map_1") / "a.bin", "a");
  writeFileAtomically(artefactDir(dir_, "maps", "map_2") / "b.bin", "b");
  removeArtefacts(dir_, "maps", "map_1");
  EXPECT_FALSE(fs::exists(dir_ / "maps" / "map_1"));
  EXPECT_TRUE(fs::exists(dir_ / "maps" / "map_2" / "b.bin"));
  removeArtefacts(dir_, "maps", "map_1");  // missing is fine
}

}  // namespace
}  // namespace okrobot::store
