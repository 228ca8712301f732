// Scans: the library of uploaded scans and the read routes (list, info, delete, thumbnail,
// frame JPEGs, colour-mapped depth PNGs). Uploads are in routes_uploads.cpp.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>

#include "engine/core/error.h"
#include "engine/core/json_io.h"
#include "engine/scan/scan.h"
#include "server/http/problem.h"
#include "server/routes_common.h"
#include "server/scan_library.h"
#include "server/server.h"

namespace okrobot::server {

namespace fs = std::filesystem;

namespace {

std::size_t frameIndex(const Request& request, const scan::Scan& scan) {
  const std::string text = request.params.at("n");
  const auto n = parseUnsignedField(text, "n");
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
  cv::Mat gray(frame.depth_height, frame.depth_width, CV_8UC1);
  cv::Mat mask(frame.depth_height, frame.depth_width, CV_8UC1);
  for (int y = 0; y < frame.depth_height; ++y)
    for (int x = 0; x < frame.depth_width; ++x) {
      const float d = frame.depth[static_cast<std::size_t>(y) * frame.depth_width + x];
      const bool ok = std::isfinite(d) && d > 0;
      mask.at<std::uint8_t>(y, x) = ok ? 255 : 0;
      gray.at<std::uint8_t>(y, x) = ok ? static_cast<std::uint8_t>(std::clamp((d - lo) / (hi - lo), 0.f, 1.f) * 255) : 0;
    }
  cv::Mat colour;
  cv::applyColorMap(gray, colour, cv::COLORMAP_TURBO);
  colour.setTo(cv::Scalar(0, 0, 0), ~mask);
  std::vector<std::uint8_t> png;
  cv::imencode(".png", colour, png);
  return std::string(png.begin(), png.end());
}

}  // namespace

void addScanRoutes(Services& services) {
  auto library = std::make_shared<ScanLibrary>(services);
  auto& router = services.router;
  addUploadRoutes(services, library);

  router.add({.method = "GET", .pattern = "/api/v1/scans", .handler = [&services](Request&, Reply reply) {
                nlohmann::json scans = nlohmann::json::array();
                for (const auto& row : services.store.scans()) scans.push_back(scanJson(row));
                reply(Response::json({{"scans", scans}}));
              }});

  router.add({.method = "GET", .pattern = "/api/v1/scans/{id}", .handler = [&services](Request& request, Reply reply) {
                const auto row = services.store.scan(request.params.at("id"));
                if (!row) throw Error(Code::not_found, "no scan " + quoteInput(request.params.at("id")), "id");
                reply(Response::json(scanJson(*row)));
              }});

  router.add({.method = "DELETE", .pattern = "/api/v1/scans/{id}", .handler = [&services, library](Request& request, Reply reply) {
                const auto row = services.store.scan(request.params.at("id"));
                if (!row) throw Error(Code::not_found, "no scan " + quoteInput(request.params.at("id")), "id");
                library->forget(row->id);
                services.store.deleteScan(row->id);
                std::error_code ec;
                fs::remove(row->path, ec);
                services.hub.publish("scans", {{"event", "deleted"}, {"scan_id", row->id}});
                reply(Response::empty(204));
              }});

  // Reads of scan files (zip entries, JPEGs, depth decoding) run off the I/O threads: JPEG bytes on
  // the file-I/O pool, depth decoding (engine work) on the engine pool.
  router.add({.method = "GET", .pattern = "/api/v1/scans/{id}/thumbnail.jpg", .handler = [library, &services](Request& request, Reply reply) {
                offload(services.files, request, reply, [library, id = request.params.at("id")] {
                  auto scan = library->reader(id);
                  auto icon = scan->iconJpeg();
                  return jpegResponse(icon.empty() ? scan->rgbJpeg(0) : std::move(icon));
                });
              }});

  router.add({.method = "GET", .pattern = "/api/v1/scans/{id}/frames/{n}.jpg", .handler = [library, &services](Request& request, Reply reply) {
                offload(services.files, request, reply, [library, request] {
                  auto scan = library->reader(request.params.at("id"));
                  return jpegResponse(scan->rgbJpeg(frameIndex(request, *scan)));
                });
              }});

  router.add({.method = "GET", .pattern = "/api/v1/scans/{id}/frames/{n}/depth.png",
              .handler = [library, &services](Request& request, Reply reply) {
                offload(services.pool, request, reply, [library, request] {
                  auto scan = library->reader(request.params.at("id"));
                  const auto n = frameIndex(request, *scan);
                  // Bounded: refused with 503 + Retry-After while too many pixels are being decoded.
                  const auto& info = scan->info();
                  auto budget =
                      library->reservePixels(static_cast<std::uint64_t>(info.depth_width) * info.depth_height);
                  Response response;
                  response.content_type = "image/png";
                  response.body = depthPng(scan->frame(n, {.rgb = false, .depth = true, .confidence = false}));
                  response.header("Cache-Control", "public, max-age=3600");
                  return response;
                });
              }});

  // Scans that were indexing when the server stopped: indexed again, or quarantined.
  library->resumeInterrupted();
}

}  // namespace okrobot::server
