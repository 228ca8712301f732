// Scans: tus 1.0 resumable uploads (core + creation + termination), the plain streamed
// POST /api/v1/scans, indexing on the engine pool, and the scan read routes (info, thumbnail,
// frame JPEGs, colour-mapped depth PNGs).
#include <fcntl.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "engine/core/error.h"
#include "engine/scan/image_codec.h"
#include "engine/scan/scan.h"
#include "engine/scan/scan_summary.h"
#include "server/http/problem.h"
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

/// A display name safe to show and store: the last path component, printable, <= 200 chars.
std::string cleanName(std::string name) {
  name = fs::path(name).filename().string();
  std::string out;
  for (unsigned char c : name)
    if (c >= 0x20 && c != 0x7f && c != '/' && c != '\\') out.push_back(static_cast<char>(c));
  if (out.size() > 200) out.resize(200);
  return out.empty() ? "scan.r3d" : out;
}

std::uint64_t parseUnsigned(const std::string& text, const std::string& field) {
  if (text.empty() || text.size() > 19 || text.find_first_not_of("0123456789") != std::string::npos)
    throw Error(Code::invalid_argument, field + " must be a non-negative integer, got '" + text + "'", field);
  return std::stoull(text);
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

std::uint64_t fileSize(const std::string& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  return ec ? 0 : size;
}

}  // namespace

/// Scans known to the server: registration, indexing and cached open readers. Thread-safe.
class ScanLibrary : public std::enable_shared_from_this<ScanLibrary> {
 public:
  explicit ScanLibrary(Server& server) : server_(server) {}

  fs::path scansDir() const { return fs::path(server_.config().data_dir) / "scans"; }
  fs::path uploadsDir() const { return fs::path(server_.config().data_dir) / "uploads"; }

  /// Move a complete file into the library and index it on the engine pool. The row exists
  /// (state `indexing`) before this returns.
  store::ScanRow registerFile(const fs::path& file, const std::string& name) {
    store::ScanRow row;
    row.id = store::newId("scan");
    row.name = cleanName(name);
    row.path = (scansDir() / (row.id + ".r3d")).string();
    std::error_code ec;
    fs::rename(file, row.path, ec);
    if (ec) throw Error(Code::io_error, "cannot move the upload into the library: " + ec.message());
    row.size_bytes = fileSize(row.path);
    row.state = "indexing";
    row.info_json = "{}";
    row.created = row.updated = store::nowSeconds();
    server_.store().insertScan(row);
    server_.hub().publish("scans", {{"event", "indexing"}, {"scan_id", row.id}, {"name", row.name}});
    index(row.id, row.path);
    return row;
  }

  void index(const std::string& id, const std::string& path) {
    auto self = shared_from_this();
    server_.pool().post([self, id, path] {
      try {
        auto scan = scan::openScan(path);
        const auto summary = scan::summarizeScan(*scan);
        nlohmann::json info = {
            {"frames", summary.frames},
            {"fps", summary.fps},
            {"duration_s", summary.duration_s},
            {"rgb_size", {summary.rgb_width, summary.rgb_height}},
            {"depth_size", {summary.depth_width, summary.depth_height}},
            {"camera_type", summary.camera_type == scan::CameraType::lidar ? "lidar" : "faceid"},
            {"has_confidence", summary.has_confidence},
            {"depth_m", {{"min", summary.depth_min_m}, {"median", summary.depth_median_m}, {"max", summary.depth_max_m}}},
            {"confidence_histogram", summary.confidence_histogram},
            {"trajectory_m", summary.trajectory_m},
            {"format", scan->info().format == scan::ScanFormat::r3d ? "r3d" : "exr_jpg"},
            {"ground_truth", !scan->extraEntries().empty()},
        };
        self->server_.store().updateScanState(id, "ready", "", info.dump());
        {
          std::lock_guard lock(self->mutex_);
          self->open_[id] = std::shared_ptr<scan::Scan>(std::move(scan));
        }
        self->server_.hub().publish("scans", {{"event", "ready"}, {"scan_id", id}, {"info", info}});
      } catch (const std::exception& e) {
        self->server_.store().updateScanState(id, "invalid", e.what(), "{}");
        self->server_.hub().publish("scans", {{"event", "invalid"}, {"scan_id", id}, {"error", e.what()}});
        spdlog::info("scan {} is invalid: {}", id, e.what());
      }
    });
  }

  /// An open reader of a ready scan (opened on first use and cached).
  std::shared_ptr<scan::Scan> reader(const std::string& id) {
    {
      std::lock_guard lock(mutex_);
      if (auto it = open_.find(id); it != open_.end()) return it->second;
    }
    const auto row = readyRow(id);
    std::shared_ptr<scan::Scan> opened = scan::openScan(row.path);
    std::lock_guard lock(mutex_);
    return open_.emplace(id, opened).first->second;
  }

  store::ScanRow readyRow(const std::string& id) {
    auto row = server_.store().scan(id);
    if (!row) throw Error(Code::not_found, "no scan '" + id + "'", "id");
    if (row->state != "ready")
      throw Error(Code::conflict, "scan '" + id + "' is " + row->state + (row->error.empty() ? "" : ": " + row->error), "id");
    return *row;
  }

  void forget(const std::string& id) {
    std::lock_guard lock(mutex_);
    open_.erase(id);
  }

  Server& server() { return server_; }

 private:
  Server& server_;
  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<scan::Scan>> open_;
};

namespace {

nlohmann::json scanJson(const store::ScanRow& row) {
  nlohmann::json info = row.info_json.empty() ? nlohmann::json::object() : nlohmann::json::parse(row.info_json);
  nlohmann::json out = {{"id", row.id},       {"name", row.name},         {"state", row.state},
                        {"size_bytes", row.size_bytes}, {"created", row.created}, {"updated", row.updated},
                        {"error", row.error}};
  for (const auto& [key, value] : info.items()) out[key] = value;
  out["links"] = {{"self", "/api/v1/scans/" + row.id},
                  {"thumbnail", "/api/v1/scans/" + row.id + "/thumbnail.jpg"},
                  {"frame", "/api/v1/scans/" + row.id + "/frames/{n}.jpg"},
                  {"depth", "/api/v1/scans/" + row.id + "/frames/{n}/depth.png"}};
  return out;
}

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
    throw Error(Code::precondition_failed,
                "Tus-Resumable header must be 1.0.0 (got '" + version + "')", "Tus-Resumable");
}

/// Streams one PATCH body into an upload's .part file.
class TusPatchSink : public BodySink {
 public:
  TusPatchSink(std::shared_ptr<ScanLibrary> library, store::UploadRow upload)
      : library_(std::move(library)), upload_(std::move(upload)), file_(upload_.part_path, upload_.offset),
        offset_(upload_.offset), durable_(upload_.offset), started_(store::nowSeconds()), start_offset_(offset_) {}

  void write(const char* data, std::size_t size) override {
    if (offset_ + size > upload_.length)
      throw Error(Code::payload_too_large,
                  "PATCH would exceed Upload-Length " + std::to_string(upload_.length) + " bytes", "Upload-Length");
    file_.write(data, size);
    offset_ += size;
    if (offset_ - durable_ >= kCheckpointBytes) checkpoint();
  }

  Response finish() override {
    checkpoint();
    Response response = tusResponse(204);
    response.header("Upload-Offset", std::to_string(offset_));
    if (offset_ == upload_.length) {
      const auto scan = library_->registerFile(upload_.part_path, upload_.filename);
      library_->server().store().setUploadScan(upload_.id, scan.id);
      library_->server().hub().publish(
          "scans", {{"event", "upload_complete"}, {"upload_id", upload_.id}, {"scan_id", scan.id}});
      response.header("X-Scan-Id", scan.id);
    }
    return response;
  }

  void abort() noexcept override {
    try {
      checkpoint();
    } catch (const std::exception& e) {
      spdlog::warn("upload {}: could not record offset: {}", upload_.id, e.what());
    }
  }

 private:
  void checkpoint() {
    if (offset_ == durable_) return;
    file_.sync();
    const double now = store::nowSeconds();
    library_->server().store().setUploadOffset(upload_.id, offset_, now);
    durable_ = offset_;
    if (now - last_event_ >= 0.5 || offset_ == upload_.length) {
      last_event_ = now;
      const double rate = (offset_ - start_offset_) / std::max(1e-3, now - started_);
      library_->server().hub().publish("scans", {{"event", "upload_progress"}, {"upload_id", upload_.id},
                                                 {"offset", offset_}, {"length", upload_.length},
                                                 {"bytes_per_s", std::round(rate)}});
    }
  }

  std::shared_ptr<ScanLibrary> library_;
  store::UploadRow upload_;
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

std::size_t frameIndex(const Request& request, const scan::Scan& scan) {
  const std::string text = request.params.at("n");
  const auto n = parseUnsigned(text, "n");
  if (n >= scan.info().frame_count)
    throw Error(Code::not_found,
                "frame " + text + " does not exist (the scan has " + std::to_string(scan.info().frame_count) + ")", "n");
  return static_cast<std::size_t>(n);
}

Response jpegResponse(std::vector<std::uint8_t> bytes) {
  Response response;
  response.content_type = "image/jpeg";
  response.body.assign(bytes.begin(), bytes.end());
  response.header("Cache-Control", "public, max-age=3600");
  return response;
}

/// Depth in metres -> a colour PNG (turbo colour map over the frame's 2nd..98th percentile, black = no reading).
std::string depthPng(const scan::Frame& frame) {
  std::vector<float> valid;
  for (float d : frame.depth)
    if (std::isfinite(d) && d > 0) valid.push_back(d);
  float lo = 0, hi = 1;
  if (!valid.empty()) {
    std::nth_element(valid.begin(), valid.begin() + valid.size() / 50, valid.end());
    lo = valid[valid.size() / 50];
    std::nth_element(valid.begin(), valid.begin() + valid.size() * 49 / 50, valid.end());
    hi = std::max(lo + 0.01f, valid[valid.size() * 49 / 50]);
  }
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(frame.depth_width) * frame.depth_height * 3, 0);
  for (int y = 0; y < frame.depth_height; ++y)
    for (int x = 0; x < frame.depth_width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * frame.depth_width + x;
      const float d = frame.depth[i];
      if (!(std::isfinite(d) && d > 0)) continue;  // black: no reading
      const auto c = scan::turboRgb(static_cast<std::uint8_t>(std::clamp((d - lo) / (hi - lo), 0.f, 1.f) * 255));
      std::memcpy(&rgb[3 * i], c.data(), 3);
    }
  const std::vector<std::uint8_t> png = scan::encodePng(rgb, frame.depth_width, frame.depth_height, scan::PngPixels::rgb);
  return std::string(png.begin(), png.end());
}

}  // namespace

void addScanRoutes(Server& server) {
  auto library = std::make_shared<ScanLibrary>(server);
  auto& router = server.router();
  const auto& uploads = server.config().uploads;

  // Remove uploads nobody finished within uploads.expire_hours (at start and whenever one is created).
  auto expire = [&server, hours = uploads.expire_hours] {
    for (const auto& stale : server.store().staleUploads(store::nowSeconds() - hours * 3600)) {
      std::error_code ec;
      fs::remove(stale.part_path, ec);
      server.store().deleteUpload(stale.id);
      spdlog::info("upload {} expired after {} h without progress", stale.id, hours);
    }
  };
  expire();

  addTusRoute(router, {.method = "OPTIONS", .pattern = "/api/v1/uploads", .handler = [&server](Request&, Reply reply) {
                Response r = tusResponse(204);
                r.header("Tus-Version", kTusVersion);
                r.header("Tus-Extension", "creation,termination");
                r.header("Tus-Max-Size", std::to_string(server.config().uploads.max_bytes));
                reply(std::move(r));
              }});

  addTusRoute(router, {.method = "POST", .pattern = "/api/v1/uploads", .handler = [&server, library, expire](Request& request, Reply reply) {
                requireTus(request);
                if (!request.header("upload-defer-length").empty())
                  throw Error(Code::invalid_argument, "Upload-Defer-Length is not supported: send Upload-Length",
                              "Upload-Defer-Length");
                const auto length = parseUnsigned(request.header("upload-length"), "Upload-Length");
                const auto max = server.config().uploads.max_bytes;
                if (length > max)
                  throw Error(Code::payload_too_large,
                              "Upload-Length " + std::to_string(length) + " exceeds uploads.max_bytes " + std::to_string(max),
                              "Upload-Length");
                if (length == 0) throw Error(Code::invalid_argument, "Upload-Length must be > 0", "Upload-Length");
                expire();
                store::UploadRow row;
                row.id = store::newId("upl");
                row.length = length;
                row.metadata = request.header("upload-metadata");
                row.filename = cleanName(metadataFilename(row.metadata));
                row.part_path = (library->uploadsDir() / (row.id + ".part")).string();
                row.created = row.updated = store::nowSeconds();
                { PartFile create(row.part_path, 0); }
                server.store().insertUpload(row);
                server.hub().publish("scans", {{"event", "upload_created"}, {"upload_id", row.id},
                                               {"length", length}, {"filename", row.filename}});
                Response r = tusResponse(201);
                r.header("Location", "/api/v1/uploads/" + row.id);
                r.header("Upload-Offset", "0");
                reply(std::move(r));
              }});

  // The durable offset: the .part file's size (bytes reach the file before they are
  // acknowledged), never beyond the declared length.
  auto currentUpload = [&server](const std::string& id) {
    auto row = server.store().upload(id);
    if (!row) throw Error(Code::not_found, "no upload '" + id + "'", "id");
    if (row->scan_id.empty()) {
      const auto size = std::min(fileSize(row->part_path), row->length);
      if (size != row->offset) {
        row->offset = size;
        server.store().setUploadOffset(row->id, size, row->updated);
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
                              "PATCH needs Content-Type application/offset+octet-stream (got '" +
                                  request.header("content-type") + "')",
                              "Content-Type");
                const auto claimed = parseUnsigned(request.header("upload-offset"), "Upload-Offset");
                const auto row = currentUpload(request.params.at("id"));
                if (!row.scan_id.empty()) throw Error(Code::conflict, "upload is already complete", "id");
                if (claimed != row.offset)
                  throw Error(Code::conflict,
                              "Upload-Offset " + std::to_string(claimed) + " does not match the server's offset " +
                                  std::to_string(row.offset),
                              "Upload-Offset");
                const std::string length = request.header("content-length");
                if (!length.empty() && row.offset + parseUnsigned(length, "Content-Length") > row.length)
                  throw Error(Code::payload_too_large, "PATCH would exceed Upload-Length", "Content-Length");
                return std::make_unique<TusPatchSink>(library, row);
              }});

  addTusRoute(router, {.method = "DELETE", .pattern = "/api/v1/uploads/{id}", .handler = [&server](Request& request, Reply reply) {
                requireTus(request);
                const auto row = server.store().upload(request.params.at("id"));
                if (!row) throw Error(Code::not_found, "no upload '" + request.params.at("id") + "'", "id");
                std::error_code ec;
                if (row->scan_id.empty()) fs::remove(row->part_path, ec);
                server.store().deleteUpload(row->id);
                reply(tusResponse(204));
              }});

  router.add({.method = "POST", .pattern = "/api/v1/scans",
              .sink = [library, &server](Request& request) -> std::unique_ptr<BodySink> {
                const auto max = server.config().uploads.max_bytes;
                const std::string length = request.header("content-length");
                if (!length.empty() && parseUnsigned(length, "Content-Length") > max)
                  throw Error(Code::payload_too_large,
                              "Content-Length " + length + " exceeds uploads.max_bytes " + std::to_string(max),
                              "Content-Length");
                if (length.empty() && request.header("transfer-encoding").empty())
                  throw Error(Code::invalid_argument, "send the scan file as the request body", "body");
                std::string name = request.queryOr("name", request.header("x-filename"));
                return std::make_unique<PlainScanSink>(library, name.empty() ? "scan.r3d" : name, max);
              }});

  router.add({.method = "GET", .pattern = "/api/v1/scans", .handler = [&server](Request&, Reply reply) {
                nlohmann::json scans = nlohmann::json::array();
                for (const auto& row : server.store().scans()) scans.push_back(scanJson(row));
                reply(Response::json({{"scans", scans}}));
              }});

  router.add({.method = "GET", .pattern = "/api/v1/scans/{id}", .handler = [&server](Request& request, Reply reply) {
                const auto row = server.store().scan(request.params.at("id"));
                if (!row) throw Error(Code::not_found, "no scan '" + request.params.at("id") + "'", "id");
                reply(Response::json(scanJson(*row)));
              }});

  router.add({.method = "DELETE", .pattern = "/api/v1/scans/{id}", .handler = [&server, library](Request& request, Reply reply) {
                const auto row = server.store().scan(request.params.at("id"));
                if (!row) throw Error(Code::not_found, "no scan '" + request.params.at("id") + "'", "id");
                library->forget(row->id);
                server.store().deleteScan(row->id);
                std::error_code ec;
                fs::remove(row->path, ec);
                server.hub().publish("scans", {{"event", "deleted"}, {"scan_id", row->id}});
                reply(Response::empty(204));
              }});

  router.add({.method = "GET", .pattern = "/api/v1/scans/{id}/thumbnail.jpg", .handler = [library](Request& request, Reply reply) {
                auto scan = library->reader(request.params.at("id"));
                auto icon = scan->iconJpeg();
                reply(jpegResponse(icon.empty() ? scan->rgbJpeg(0) : std::move(icon)));
              }});

  router.add({.method = "GET", .pattern = "/api/v1/scans/{id}/frames/{n}.jpg", .handler = [library](Request& request, Reply reply) {
                auto scan = library->reader(request.params.at("id"));
                reply(jpegResponse(scan->rgbJpeg(frameIndex(request, *scan))));
              }});

  router.add({.method = "GET", .pattern = "/api/v1/scans/{id}/frames/{n}/depth.png",
              .handler = [library, &server](Request& request, Reply reply) {
                auto scan = library->reader(request.params.at("id"));
                const auto n = frameIndex(request, *scan);
                // Decoding depth is engine work: run it on the pool, answer from there.
                const std::string path = request.path;
                server.pool().post([scan, n, reply, path] {
                  try {
                    Response response;
                    response.content_type = "image/png";
                    response.body = depthPng(scan->frame(n, {.rgb = false, .depth = true, .confidence = false}));
                    response.header("Cache-Control", "public, max-age=3600");
                    reply(std::move(response));
                  } catch (const Error& e) {
                    reply(problemResponse(e, path));
                  }
                });
              }});

  // Scans that were indexing when the server stopped are indexed again.
  for (const auto& row : server.store().scans())
    if (row.state == "indexing") library->index(row.id, row.path);
}

}  // namespace okrobot::server
