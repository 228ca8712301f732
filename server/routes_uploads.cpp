// Uploads: tus 1.0 resumable uploads (core + creation + termination) and the plain streamed
// POST /api/v1/scans. Complete files go to the ScanLibrary, which indexes them.
#include <fcntl.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "server/http/problem.h"
#include "server/routes_common.h"
#include "server/scan_library.h"
#include "server/server.h"

namespace okrobot::server {

namespace fs = std::filesystem;

namespace {

constexpr const char* kTusVersion = "1.0.0";
constexpr std::uint64_t kCheckpointBytes = 8ull << 20;  // offset made durable at least this often

std::string base64Decode(const std::string& text) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+' || c == '-') return 62;
    if (c == '/' || c == '_') return 63;
    return -1;
  };
  std::string out;
  int bits = 0;
  unsigned buffer = 0;
  for (char c : text) {
    if (c == '=') break;
    const int v = value(c);
    if (v < 0) throw Error(Code::invalid_argument, "Upload-Metadata value is not base64", "Upload-Metadata");
    buffer = (buffer << 6) | static_cast<unsigned>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<char>((buffer >> bits) & 0xFF));
    }
  }
  return out;
}

/// Parse tus Upload-Metadata ("key base64,key2 base64") and return the decoded `filename`.
std::string metadataFilename(const std::string& metadata) {
  std::size_t start = 0;
  while (start < metadata.size()) {
    auto comma = metadata.find(',', start);
    if (comma == std::string::npos) comma = metadata.size();
    std::string pair = metadata.substr(start, comma - start);
    while (!pair.empty() && pair.front() == ' ') pair.erase(pair.begin());
    const auto space = pair.find(' ');
    const std::string key = pair.substr(0, space);
    if (key == "filename" || key == "name") return space == std::string::npos ? "" : base64Decode(pair.substr(space + 1));
    start = comma + 1;
  }
  return "";
}

/// An append-only file descriptor (the .part file of an upload).
class PartFile {
 public:
  PartFile(const std::string& path, std::uint64_t offset) {
    fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throw Error(Code::io_error, "cannot open upload file: " + std::string(std::strerror(errno)));
    // Whatever lies beyond the durable offset is discarded (a write cut off by a crash).
    if (::ftruncate(fd_, static_cast<off_t>(offset)) != 0 || ::lseek(fd_, static_cast<off_t>(offset), SEEK_SET) < 0) {
      ::close(fd_);
      throw Error(Code::io_error, "cannot position upload file: " + std::string(std::strerror(errno)));
    }
  }
  ~PartFile() {
    if (fd_ >= 0) ::close(fd_);
  }
  PartFile(const PartFile&) = delete;
  PartFile& operator=(const PartFile&) = delete;
  void write(const char* data, std::size_t size) {
    while (size > 0) {
      const ssize_t n = ::write(fd_, data, size);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) throw Error(Code::io_error, "writing the upload failed: " + std::string(std::strerror(errno)));
      data += n;
      size -= static_cast<std::size_t>(n);
    }
  }
  void sync() { ::fdatasync(fd_); }

 private:
  int fd_ = -1;
};


nlohmann::json uploadJson(const store::UploadRow& row) {
  return {{"id", row.id},           {"length", row.length},   {"offset", row.offset},
          {"filename", row.filename}, {"created", row.created}, {"updated", row.updated},
          {"complete", row.offset == row.length},
          {"scan_id", row.scan_id.empty() ? nlohmann::json(nullptr) : nlohmann::json(row.scan_id)}};
}

Response tusResponse(int status) { return Response::empty(status); }

/// Every tus route answers with Tus-Resumable, its errors included (tus 1.0 core).
void addTusRoute(Router& router, Route route) {
  route.response_headers.emplace_back("Tus-Resumable", kTusVersion);
  router.add(std::move(route));
}

void requireTus(const Request& request) {
  const std::string version = request.header("tus-resumable");
  if (version != kTusVersion)
    throw Error(Code::precondition_failed, "Tus-Resumable header must be 1.0.0 (got " + quoteInput(version) + ")",
                "Tus-Resumable");
}

Error terminatedError() {
  return Error(Code::conflict,
               "this PATCH was ended while writing: the upload was deleted, or a newer PATCH took it over", "id");
}

/// Streams one PATCH body into an upload's .part file. Holds the upload's lease: one PATCH at a
/// time, and a DELETE meanwhile ends it at its next chunk.
class TusPatchSink : public BodySink {
 public:
  TusPatchSink(std::shared_ptr<ScanLibrary> library, store::UploadRow upload, std::shared_ptr<UploadLease> lease)
      : library_(std::move(library)), upload_(std::move(upload)), lease_(std::move(lease)),
        file_(upload_.part_path, upload_.offset), offset_(upload_.offset), durable_(upload_.offset),
        started_(store::nowSeconds()), start_offset_(offset_) {}

  void write(const char* data, std::size_t size) override {
    if (lease_->terminated) throw terminatedError();
    if (offset_ + size > upload_.length)
      throw Error(Code::payload_too_large,
                  "PATCH would exceed Upload-Length " + std::to_string(upload_.length) + " bytes", "Upload-Length");
    file_.write(data, size);
    offset_ += size;
    if (offset_ - durable_ >= kCheckpointBytes) checkpoint();
  }

  Response finish() override {
    if (lease_->terminated) throw terminatedError();
    checkpoint();
    Response response = tusResponse(204);
    response.header("Upload-Offset", std::to_string(offset_));
    if (offset_ == upload_.length) {
      std::string scan_id;
      const bool registered = library_->unlessTerminated(*lease_, [&] {
        scan_id = library_->registerFile(upload_.part_path, upload_.filename).id;
        library_->services().store.setUploadScan(upload_.id, scan_id);
      });
      if (!registered) throw terminatedError();
      library_->services().hub.publish(
          "scans", {{"event", "upload_complete"}, {"upload_id", upload_.id}, {"scan_id", scan_id}});
      response.header("X-Scan-Id", scan_id);
    }
    return response;
  }

  void onInterrupt(std::function<void()> interrupt) override {
    library_->setInterrupt(*lease_, std::move(interrupt));
  }

  void abort() noexcept override {
    if (lease_->terminated) return;
    try {
      checkpoint();
    } catch (const std::exception& e) {
      spdlog::warn("upload {}: could not record offset: {}", upload_.id, e.what());
    }
  }

 private:
  void checkpoint() {
    if (offset_ == durable_ || lease_->terminated) return;
    file_.sync();
    const double now = store::nowSeconds();
    library_->services().store.setUploadOffset(upload_.id, offset_, now);
    durable_ = offset_;
    if (now - last_event_ >= 0.5 || offset_ == upload_.length) {
      last_event_ = now;
      const double rate = (offset_ - start_offset_) / std::max(1e-3, now - started_);
      library_->services().hub.publish("scans", {{"event", "upload_progress"}, {"upload_id", upload_.id},
                                                 {"offset", offset_}, {"length", upload_.length},
                                                 {"bytes_per_s", std::round(rate)}});
    }
  }

  std::shared_ptr<ScanLibrary> library_;
  store::UploadRow upload_;
  std::shared_ptr<UploadLease> lease_;
  PartFile file_;
  std::uint64_t offset_;
  std::uint64_t durable_;
  double started_;
  std::uint64_t start_offset_;
  double last_event_ = 0;
};

/// Streams a plain POST /api/v1/scans body to a temp file, then registers it.
class PlainScanSink : public BodySink {
 public:
  PlainScanSink(std::shared_ptr<ScanLibrary> library, std::string name, std::uint64_t max_bytes)
      : library_(std::move(library)), name_(std::move(name)), max_bytes_(max_bytes),
        path_((library_->uploadsDir() / (store::newId("post") + ".part")).string()), file_(path_, 0) {}
  ~PlainScanSink() override {
    if (!done_) {
      std::error_code ec;
      fs::remove(path_, ec);
    }
  }

  void write(const char* data, std::size_t size) override {
    written_ += size;
    if (written_ > max_bytes_)
      throw Error(Code::payload_too_large, "scan exceeds uploads.max_bytes (" + std::to_string(max_bytes_) + " bytes)",
                  "body");
    file_.write(data, size);
  }

  Response finish() override {
    if (written_ == 0) throw Error(Code::invalid_argument, "the request body is empty: send the scan file", "body");
    file_.sync();
    const auto row = library_->registerFile(path_, name_);
    done_ = true;
    Response response = Response::json(scanJson(row), 201);
    response.header("Location", "/api/v1/scans/" + row.id);
    return response;
  }

 private:
  std::shared_ptr<ScanLibrary> library_;
  std::string name_;
  std::uint64_t max_bytes_;
  std::string path_;
  PartFile file_;
  std::uint64_t written_ = 0;
  bool done_ = false;
};

}  // namespace

void addUploadRoutes(Services& services, const std::shared_ptr<ScanLibrary>& library) {
  auto& router = services.router;
  const auto& uploads = services.config.uploads;

  // Remove uploads nobody finished within uploads.expire_hours (at start and whenever one is created).
  auto expire = [&services, hours = uploads.expire_hours] {
    for (const auto& stale : services.store.staleUploads(store::nowSeconds() - hours * 3600)) {
      std::error_code ec;
      fs::remove(stale.part_path, ec);
      services.store.deleteUpload(stale.id);
      spdlog::info("upload {} expired after {} h without progress", stale.id, hours);
    }
  };
  expire();

  addTusRoute(router, {.method = "OPTIONS", .pattern = "/api/v1/uploads", .handler = [&services](Request&, Reply reply) {
                Response r = tusResponse(204);
                r.header("Tus-Version", kTusVersion);
                r.header("Tus-Extension", "creation,termination");
                r.header("Tus-Max-Size", std::to_string(services.config.uploads.max_bytes));
                reply(std::move(r));
              }});

  addTusRoute(router, {.method = "POST", .pattern = "/api/v1/uploads", .handler = [&services, library, expire](Request& request, Reply reply) {
                requireTus(request);
                if (!request.header("upload-defer-length").empty())
                  throw Error(Code::invalid_argument, "Upload-Defer-Length is not supported: send Upload-Length",
                              "Upload-Defer-Length");
                const auto length = parseUnsignedField(request.header("upload-length"), "Upload-Length");
                const auto max = services.config.uploads.max_bytes;
                if (length > max)
                  throw Error(Code::payload_too_large,
                              "Upload-Length " + std::to_string(length) + " exceeds uploads.max_bytes " + std::to_string(max),
                              "Upload-Length");
                if (length == 0) throw Error(Code::invalid_argument, "Upload-Length must be > 0", "Upload-Length");
                store::UploadRow row;
                row.metadata = request.header("upload-metadata");
                // Validated before anything is created, so a refused upload leaves no file behind.
                row.filename = cleanScanName(metadataFilename(row.metadata), "Upload-Metadata");
                expire();
                row.id = store::newId("upl");
                row.length = length;
                row.part_path = (library->uploadsDir() / (row.id + ".part")).string();
                row.created = row.updated = store::nowSeconds();
                { PartFile create(row.part_path, 0); }
                services.store.insertUpload(row);
                services.hub.publish("scans", {{"event", "upload_created"}, {"upload_id", row.id},
                                               {"length", length}, {"filename", row.filename}});
                Response r = tusResponse(201);
                r.header("Location", "/api/v1/uploads/" + row.id);
                r.header("Upload-Offset", "0");
                reply(std::move(r));
              }});

  // The durable offset: the .part file's size (bytes reach the file before they are
  // acknowledged), never beyond the declared length.
  auto currentUpload = [&services](const std::string& id) {
    auto row = services.store.upload(id);
    if (!row) throw Error(Code::not_found, "no upload " + quoteInput(id), "id");
    if (row->scan_id.empty()) {
      const auto size = std::min(fileSizeOrZero(row->part_path), row->length);
      if (size != row->offset) {
        row->offset = size;
        services.store.setUploadOffset(row->id, size, row->updated);
      }
    }
    return *row;
  };

  addTusRoute(router, {.method = "HEAD", .pattern = "/api/v1/uploads/{id}", .handler = [currentUpload](Request& request, Reply reply) {
                const auto row = currentUpload(request.params.at("id"));
                Response r = tusResponse(200);
                r.header("Upload-Offset", std::to_string(row.offset));
                r.header("Upload-Length", std::to_string(row.length));
                r.header("Cache-Control", "no-store");
                if (!row.metadata.empty()) r.header("Upload-Metadata", row.metadata);
                reply(std::move(r));
              }});

  addTusRoute(router, {.method = "GET", .pattern = "/api/v1/uploads/{id}", .handler = [currentUpload](Request& request, Reply reply) {
                reply(Response::json(uploadJson(currentUpload(request.params.at("id")))));
              }});

  addTusRoute(router, {.method = "PATCH", .pattern = "/api/v1/uploads/{id}",
              .sink = [library, currentUpload](Request& request) -> std::unique_ptr<BodySink> {
                requireTus(request);
                if (request.header("content-type") != "application/offset+octet-stream")
                  throw Error(Code::unsupported_media,
                              "PATCH needs Content-Type application/offset+octet-stream (got " +
                                  quoteInput(request.header("content-type")) + ")",
                              "Content-Type");
                const auto claimed = parseUnsignedField(request.header("upload-offset"), "Upload-Offset");
                // The lease first: the offset checked below cannot move while this PATCH holds it.
                auto lease = library->leaseUpload(request.params.at("id"));
                const auto row = currentUpload(request.params.at("id"));
                if (!row.scan_id.empty()) throw Error(Code::conflict, "upload is already complete", "id");
                if (claimed != row.offset)
                  throw Error(Code::conflict,
                              "Upload-Offset " + std::to_string(claimed) + " does not match the server's offset " +
                                  std::to_string(row.offset),
                              "Upload-Offset");
                const std::string length = request.header("content-length");
                if (!length.empty() && row.offset + parseUnsignedField(length, "Content-Length") > row.length)
                  throw Error(Code::payload_too_large, "PATCH would exceed Upload-Length", "Content-Length");
                return std::make_unique<TusPatchSink>(library, row, std::move(lease));
              }});

  addTusRoute(router, {.method = "DELETE", .pattern = "/api/v1/uploads/{id}", .handler = [&services, library](Request& request, Reply reply) {
                requireTus(request);
                const auto row = services.store.upload(request.params.at("id"));
                if (!row) throw Error(Code::not_found, "no upload " + quoteInput(request.params.at("id")), "id");
                library->terminateUpload(row->id, [&] {
                  const auto now = services.store.upload(row->id);  // a PATCH may have just completed it
                  std::error_code ec;
                  if (now && now->scan_id.empty()) fs::remove(now->part_path, ec);
                  services.store.deleteUpload(row->id);
                });
                reply(tusResponse(204));
              }});

  router.add({.method = "POST", .pattern = "/api/v1/scans",
              .sink = [library, &services](Request& request) -> std::unique_ptr<BodySink> {
                const auto max = services.config.uploads.max_bytes;
                const std::string length = request.header("content-length");
                if (!length.empty() && parseUnsignedField(length, "Content-Length") > max)
                  throw Error(Code::payload_too_large,
                              "Content-Length " + length + " exceeds uploads.max_bytes " + std::to_string(max),
                              "Content-Length");
                if (length.empty() && request.header("transfer-encoding").empty())
                  throw Error(Code::invalid_argument, "send the scan file as the request body", "body");
                const bool from_query = request.query.count("name") > 0;
                const std::string name = request.queryOr("name", request.header("x-filename"));
                return std::make_unique<PlainScanSink>(
                    library, cleanScanName(name.empty() ? "scan.r3d" : name, from_query ? "name" : "X-Filename"), max);
              }});
}

}  // namespace okrobot::server
