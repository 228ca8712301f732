#include "engine/store/atomic_file.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "engine/core/error.h"
#include "engine/store/store.h"

namespace okrobot::store {

namespace {

[[noreturn]] void ioFail(const std::string& what, const std::filesystem::path& path, int err) {
  throw Error(Code::io_error, what + " '" + path.string() + "': " + std::strerror(err), path.string());
}

void fsyncFolder(const std::filesystem::path& folder) {
  const int fd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) ioFail("cannot open folder", folder, errno);
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) ioFail("cannot fsync folder", folder, err);
}

bool safeComponent(std::string_view s) {
  if (s.empty() || s == "." || s == "..") return false;
  for (char c : s)
    if (c == '/' || c == '\\' || c == '\0') return false;
  return true;
}

}  // namespace

AtomicFileWriter::AtomicFileWriter(std::filesystem::path path) : path_(std::move(path)) {
  std::error_code ec;
  if (path_.has_parent_path()) std::filesystem::create_directories(path_.parent_path(), ec);
  if (ec) ioFail("cannot create folder for", path_, ec.value());
  // newId gives a random suffix: two writers of the same target never share a temporary file.
  tmp_path_ = path_;
  tmp_path_ += "." + newId("tmp");
  fd_ = ::open(tmp_path_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd_ < 0) ioFail("cannot create", tmp_path_, errno);
}

AtomicFileWriter::~AtomicFileWriter() {
  if (!committed_) discard();
}

void AtomicFileWriter::discard() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (::unlink(tmp_path_.c_str()) != 0 && errno != ENOENT)
    spdlog::warn("cannot remove temporary file '{}': {}", tmp_path_.string(), std::strerror(errno));
}

void AtomicFileWriter::write(std::span<const std::uint8_t> bytes) {
  if (fd_ < 0) throw Error(Code::internal, "write after commit to '" + path_.string() + "'");
  const std::uint8_t* p = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    const ssize_t n = ::write(fd_, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      ioFail("cannot write", tmp_path_, errno);
    }
    p += n;
    left -= static_cast<std::size_t>(n);
    size_ += static_cast<std::uint64_t>(n);
  }
}

void AtomicFileWriter::write(std::string_view bytes) {
  write(std::span(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()));
}

void AtomicFileWriter::commit() {
  if (fd_ < 0) throw Error(Code::internal, "commit twice of '" + path_.string() + "'");
  if (::fsync(fd_) != 0) ioFail("cannot fsync", tmp_path_, errno);
  const int rc = ::close(fd_);
  fd_ = -1;
  if (rc != 0) ioFail("cannot close", tmp_path_, errno);
  if (::rename(tmp_path_.c_str(), path_.c_str()) != 0) ioFail("cannot rename into", path_, errno);
  committed_ = true;  // the rename happened: the temporary name is gone either way
  fsyncFolder(path_.has_parent_path() ? path_.parent_path() : std::filesystem::path("."));
}

void writeFileAtomically(const std::filesystem::path& path, std::string_view bytes) {
  AtomicFileWriter writer(path);
  writer.write(bytes);
  writer.commit();
}

std::filesystem::path artefactDir(const std::filesystem::path& data_dir, std::string_view kind, std::string_view id) {
  if (!safeComponent(kind)) throw Error(Code::invalid_argument, "bad artefact kind '" + std::string(kind) + "'");
  if (!safeComponent(id)) throw Error(Code::invalid_argument, "bad artefact id '" + std::string(id) + "'", "id");
  return data_dir / std::string(kind) / std::string(id);
}

void removeArtefacts(const std::filesystem::path& data_dir, std::string_view kind, std::string_view id) {
  std::error_code ec;
  const auto dir = artefactDir(data_dir, kind, id);
  std::filesystem::remove_all(dir, ec);
  if (ec) spdlog::warn("cannot remove artefacts '{}': {}", dir.string(), ec.message());
}

}  // namespace okrobot::store
