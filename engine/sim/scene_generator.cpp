#include "engine/sim/scene_generator.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <string>

#include "engine/core/error.h"
#include "engine/sim/rng.h"

namespace okrobot::sim {

namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

struct NamedColor {
  const char* name;
  Rgb rgb;
};

// Colours a person would name; "black" objects are also LiDAR-dark.
constexpr std::array<NamedColor, 11> kColors = {{
    {"red", {200, 35, 35}},     {"blue", {35, 75, 195}},     {"green", {45, 150, 65}},
    {"yellow", {235, 200, 35}}, {"orange", {240, 125, 25}},  {"purple", {125, 55, 160}},
    {"pink", {240, 130, 170}},  {"white", {236, 236, 230}},  {"black", {28, 28, 30}},
    {"grey", {128, 128, 132}},  {"brown", {120, 78, 44}},
}};

const NamedColor& colorNamed(const std::string& name) {
  for (const auto& c : kColors)
    if (name == c.name) return c;
  return kColors[9];
}

Rgb jitter(Rng& rng, Rgb c, int amount) {
  auto j = [&](std::uint8_t v) {
    return static_cast<std::uint8_t>(std::clamp(static_cast<int>(v) + rng.range(-amount, amount), 0, 255));
  };
  return {j(c.r), j(c.g), j(c.b)};
}

Part makePart(Shape shape, Vector3d center, Vector3d size, Rgb color, Texture texture = Texture::none,
              Material material = Material::matte, double yaw = 0.0, double wall = 0.01) {
  Part p;
  p.shape = shape;
  p.center = center;
  p.size = size;
  p.color = color;
  p.texture = texture;
  p.material = material;
  p.yaw = yaw;
  p.wall = wall;
  return p;
}

Part box(Vector3d center, Vector3d size, Rgb color, Texture texture = Texture::none,
         Material material = Material::matte) {
  return makePart(Shape::box, center, size, color, texture, material);
}

// Axis-aligned world rectangle used while laying out a room.
struct Rect {
  Vector2d min, max;
  bool overlaps(const Rect& o, double margin = 0.0) const {
    return min.x() < o.max.x() + margin && max.x() > o.min.x() - margin && min.y() < o.max.y() + margin &&
           max.y() > o.min.y() - margin;
  }
};

// A graspable or receptacle that can stand on a surface.
struct SmallThing {
  std::string label;
  ObjectKind kind;
  std::vector<Part> parts;
  double radius;  // footprint radius for spacing
  std::string color_name;
};

class Generator {
 public:
  Generator(const SceneOptions& options) : options_(options), rng_(mixSeed(options.seed, 0x5ce7e)) {}

  Scene run() {
    scene_.seed = options_.seed;
    layoutRooms();
    for (std::size_t i = 0; i < scene_.rooms.size(); ++i) furnishRoom(i);
    placeSmallThings();
    return std::move(scene_);
  }

 private:
  // ---------------------------------------------------------------- objects
  Object& addObject(const std::string& label, ObjectKind kind, const std::string& room,
                    const Eigen::Isometry3d& pose) {
    Object o;
    o.id = next_id_++;
    o.label = label;
    o.kind = kind;
    o.room = room;
    o.T_world_object = pose;
    scene_.objects.push_back(std::move(o));
    return scene_.objects.back();
  }

  // ---------------------------------------------------------------- layout
  void layoutRooms() {
    static const std::array<const char*, 6> kKinds = {"living room", "kitchen", "bedroom",
                                                      "dining room", "office",  "bedroom"};
    const int k = options_.rooms;
    const int rows = k <= 3 ? 1 : 2;
    const int cols = (k + rows - 1) / rows;
    const double t = scene_.wall_thickness;
    std::vector<double> xs = {0.0}, ys = {0.0};
    for (int c = 0; c < cols; ++c) xs.push_back(xs.back() + rng_.uniform(3.8, 5.0));
    for (int r = 0; r < rows; ++r) ys.push_back(ys.back() + rng_.uniform(3.6, 4.4));
    // cell (c, r) -> room index or -1
    std::vector<int> cell(static_cast<std::size_t>(rows * cols), -1);
    int n = 0;
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols && n < k; ++c) {
        const int idx = r * cols + (r % 2 == 0 ? c : cols - 1 - c);  // snake order keeps rooms adjacent
        cell[static_cast<std::size_t>(idx)] = n;
        Room room;
        room.name = kKinds[static_cast<std::size_t>(n)];
        if (n == 5) room.name = "second bedroom";
        const int cc = idx % cols;
        room.min = Vector2d(xs[cc] + t / 2, ys[r] + t / 2);
        room.max = Vector2d(xs[cc + 1] - t / 2, ys[r + 1] - t / 2);
        room.light = Vector3d(0.5 * (room.min.x() + room.max.x()), 0.5 * (room.min.y() + room.max.y()),
                              scene_.wall_height - 0.1);
        rooms_cell_.push_back(idx);
        scene_.rooms.push_back(room);
        ++n;
      }
    auto roomAtCell = [&](int c, int r) -> int {
      if (c < 0 || c >= cols || r < 0 || r >= rows) return -1;
      return cell[static_cast<std::size_t>(r * cols + c)];
    };
    const double h = scene_.wall_height;
    // Walls: vertical ones (along y) at xs[c], horizontal ones (along x) at ys[r], one segment per cell edge.
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c <= cols; ++c) {
        const int a = roomAtCell(c - 1, r), b = roomAtCell(c, r);
        if (a < 0 && b < 0) continue;
        const bool door = a >= 0 && b >= 0;
        addWallSegment(false, xs[c], ys[r] - t / 2, ys[r + 1] + t / 2, door, h,
                       scene_.rooms[static_cast<std::size_t>(a >= 0 ? a : b)].name);
      }
    bool rows_joined = false;
    for (int r = 0; r <= rows; ++r)
      for (int c = 0; c < cols; ++c) {
        const int a = roomAtCell(c, r - 1), b = roomAtCell(c, r);
        if (a < 0 && b < 0) continue;
        bool door = a >= 0 && b >= 0 && (!rows_joined || rng_.chance(0.4));
        if (door) rows_joined = true;
        addWallSegment(true, ys[r], xs[c] - t / 2, xs[c + 1] + t / 2, door, h,
                       scene_.rooms[static_cast<std::size_t>(a >= 0 ? a : b)].name);
      }
    // Floors and ceilings, one per room, reaching under the walls so doorways have floor.
    for (const auto& room : scene_.rooms) {
      const Vector2d c = 0.5 * (room.min + room.max);
      const Vector2d s = room.max - room.min + Vector2d(t, t);
      const bool tiles = room.name == "kitchen";
      const Rgb floor_rgb = tiles ? jitter(rng_, {196, 192, 182}, 12)
                                  : (room.name.find("bedroom") != std::string::npos
                                         ? jitter(rng_, {150, 130, 118}, 10)
                                         : jitter(rng_, {160, 112, 70}, 14));
      const Texture floor_tex = tiles ? Texture::tiles
                                      : (room.name.find("bedroom") != std::string::npos ? Texture::carpet
                                                                                       : Texture::wood);
      Object& floor = addObject("floor", ObjectKind::structure, room.name, yawPose(Vector3d(c.x(), c.y(), -0.05), 0));
      floor.parts.push_back(box(Vector3d(0, 0, 0.025), Vector3d(s.x(), s.y(), 0.05), floor_rgb, floor_tex));
      floor.surfaces.push_back({Vector2d::Zero(), s, 0.05, false});
      Object& ceiling = addObject("ceiling", ObjectKind::structure, room.name, yawPose(Vector3d(c.x(), c.y(), h), 0));
      ceiling.parts.push_back(box(Vector3d(0, 0, 0.025), Vector3d(s.x(), s.y(), 0.05), {238, 238, 234}));
    }
    // Wall colour per room: recolour wall parts by the room they face is overkill; one colour per home.
  }

  void addWallSegment(bool along_x, double at, double from, double to, bool door, double h,
                      const std::string& room_name) {
    const double t = scene_.wall_thickness;
    const Rgb rgb = wall_rgb_set_ ? wall_rgb_ : (wall_rgb_set_ = true, wall_rgb_ = jitter(rng_, {222, 214, 196}, 14));
    auto addPiece = [&](double a, double b, double z0, double z1) {
      if (b - a < 1e-3) return;
      const double mid = 0.5 * (a + b);
      const Vector3d center = along_x ? Vector3d(mid, at, 0) : Vector3d(at, mid, 0);
      Object& w = addObject("wall", ObjectKind::structure, room_name, yawPose(center, 0));
      const Vector3d size = along_x ? Vector3d(b - a, t, z1 - z0) : Vector3d(t, b - a, z1 - z0);
      w.parts.push_back(box(Vector3d(0, 0, 0.5 * (z0 + z1)), size, rgb, Texture::plaster));
    };
    if (!door) {
      addPiece(from, to, 0, h);
      return;
    }
    const double width = 0.9;
    const double lo = from + t + 0.45 + width / 2, hi = to - t - 0.45 - width / 2;
    const double c = lo < hi ? rng_.uniform(lo, hi) : 0.5 * (from + to);
    addPiece(from, c - width / 2, 0, h);
    addPiece(c + width / 2, to, 0, h);
    addPiece(c - width / 2, c + width / 2, 2.05, h);  // lintel
    Door d;
    d.center = along_x ? Vector2d(c, at) : Vector2d(at, c);
    d.wall_along_x = along_x;
    d.width = width;
    scene_.doors.push_back(d);
  }

  // ---------------------------------------------------------------- furniture placement
  struct RoomLayout {
    std::vector<Rect> solids;  // furniture footprints
    std::vector<Rect> clear;   // must stay free: door zones, access in front of furniture
  };

  RoomLayout& layoutFor(std::size_t room_index) {
    if (layouts_.size() < scene_.rooms.size()) {
      layouts_.resize(scene_.rooms.size());
      for (std::size_t i = 0; i < scene_.rooms.size(); ++i)
        for (const auto& d : scene_.doors) {
          const Vector2d half = d.wall_along_x ? Vector2d(d.width / 2 + 0.15, 1.0) : Vector2d(1.0, d.width / 2 + 0.15);
          layouts_[i].clear.push_back({d.center - half, d.center + half});
        }
    }
    return layouts_[room_index];
  }

  bool fits(std::size_t room_index, const Rect& solid, const Rect& access) {
    const Room& room = scene_.rooms[room_index];
    if (solid.min.x() < room.min.x() - 1e-6 || solid.min.y() < room.min.y() - 1e-6 ||
        solid.max.x() > room.max.x() + 1e-6 || solid.max.y() > room.max.y() + 1e-6)
      return false;
    RoomLayout& lay = layoutFor(room_index);
    for (const auto& s : lay.solids)
      if (s.overlaps(solid, 0.05) || s.overlaps(access)) return false;
    for (const auto& c : lay.clear)
      if (c.overlaps(solid)) return false;
    return true;
  }

  // Footprint of a local box [-L/2, L/2] x [-D/2, D/2] rotated by a multiple of 90 degrees.
  static Rect footprint(const Vector2d& c, double L, double D, double yaw) {
    const bool swap = std::abs(std::sin(yaw)) > 0.5;
    const Vector2d half = swap ? Vector2d(D / 2, L / 2) : Vector2d(L / 2, D / 2);
    return {c - half, c + half};
  }

  /// Place a footprint of length L (along the wall) and depth D with its local +y facing into the
  /// room and `access` metres kept free in front. Returns the pose of the base centre.
  std::optional<Eigen::Isometry3d> placeAgainstWall(std::size_t room_index, double L, double D, double access,
                                                    int tries = 60) {
    const Room& room = scene_.rooms[room_index];
    for (int i = 0; i < tries; ++i) {
      const int side = static_cast<int>(rng_.index(4));
      Vector2d n, c;
      double yaw;
      // side 0: wall at min.y (normal +y), 1: max.y, 2: min.x (normal +x), 3: max.x
      if (side < 2) {
        const double lo = room.min.x() + L / 2, hi = room.max.x() - L / 2;
        if (lo > hi) continue;
        const double x = rng_.uniform(lo, hi);
        n = side == 0 ? Vector2d(0, 1) : Vector2d(0, -1);
        c = Vector2d(x, side == 0 ? room.min.y() + D / 2 + 0.01 : room.max.y() - D / 2 - 0.01);
        yaw = side == 0 ? 0.0 : M_PI;
      } else {
        const double lo = room.min.y() + L / 2, hi = room.max.y() - L / 2;
        if (lo > hi) continue;
        const double y = rng_.uniform(lo, hi);
        n = side == 2 ? Vector2d(1, 0) : Vector2d(-1, 0);
        c = Vector2d(side == 2 ? room.min.x() + D / 2 + 0.01 : room.max.x() - D / 2 - 0.01, y);
        yaw = side == 2 ? -M_PI / 2 : M_PI / 2;
      }
      const Rect solid = footprint(c, L, D, yaw);
      const Vector2d front = c + n * (D / 2 + access / 2);
      const Rect acc = footprint(front, L, access, yaw);
      if (!fits(room_index, solid, acc)) continue;
      RoomLayout& lay = layoutFor(room_index);
      lay.solids.push_back(solid);
      lay.clear.push_back(acc);
      return yawPose(Vector3d(c.x(), c.y(), 0), yaw);
    }
    return std::nullopt;
  }

  /// Place a footprint anywhere in the room with `margin` free around it.
  std::optional<Eigen::Isometry3d> placeInMiddle(std::size_t room_index, double L, double D, double margin,
                                                 int tries = 60) {
    const Room& room = scene_.rooms[room_index];
    for (int i = 0; i < tries; ++i) {
      const double yaw = rng_.chance(0.5) ? 0.0 : M_PI / 2;
      const Rect probe = footprint(Vector2d::Zero(), L + 2 * margin, D + 2 * margin, yaw);
      const double lo_x = room.min.x() - probe.min.x(), hi_x = room.max.x() - probe.max.x();
      const double lo_y = room.min.y() - probe.min.y(), hi_y = room.max.y() - probe.max.y();
      if (lo_x > hi_x || lo_y > hi_y) continue;
      const Vector2d c(rng_.uniform(lo_x, hi_x), rng_.uniform(lo_y, hi_y));
      const Rect solid = footprint(c, L, D, yaw);
      const Rect acc = footprint(c, L + 2 * margin, D + 2 * margin, yaw);
      if (!fits(room_index, solid, acc)) continue;
      RoomLayout& lay = layoutFor(room_index);
      lay.solids.push_back(solid);
      lay.clear.push_back(acc);
      return yawPose(Vector3d(c.x(), c.y(), 0), yaw);
    }
    return std::nullopt;
  }

  // ---------------------------------------------------------------- furniture models (local +y = front)
  Rgb woodColor() {
    static const std::array<Rgb, 4> woods = {{{150, 100, 58}, {112, 74, 44}, {186, 146, 98}, {90, 60, 40}}};
    return jitter(rng_, woods[rng_.index(woods.size())], 10);
  }

  Object& table(std::size_t ri, const std::string& label, const Eigen::Isometry3d& pose, double L, double D,
                double H) {
    Object& o = addObject(label, ObjectKind::furniture, scene_.rooms[ri].name, pose);
    const Rgb wood = woodColor();
    o.parts.push_back(box(Vector3d(0, 0, H - 0.02), Vector3d(L, D, 0.04), wood, Texture::wood));
    const Rgb leg = jitter(rng_, wood, 8);
    for (int sx : {-1, 1})
      for (int sy : {-1, 1})
        o.parts.push_back(box(Vector3d(sx * (L / 2 - 0.05), sy * (D / 2 - 0.05), (H - 0.04) / 2),
                              Vector3d(0.05, 0.05, H - 0.04), leg));
    o.surfaces.push_back({Vector2d::Zero(), Vector2d(L - 0.1, D - 0.1), H, false});
    return o;
  }

  Object& cabinet(std::size_t ri, const std::string& label, const Eigen::Isometry3d& pose, double L, double D,
                  double H) {
    Object& o = addObject(label, ObjectKind::furniture, scene_.rooms[ri].name, pose);
    const Rgb body = rng_.chance(0.5) ? jitter(rng_, {235, 233, 228}, 6) : woodColor();
    o.parts.push_back(box(Vector3d(0, 0, (H - 0.03) / 2), Vector3d(L, D, H - 0.03), body,
                          Texture::none));
    o.parts.push_back(box(Vector3d(0, 0.005, H - 0.015), Vector3d(L + 0.02, D + 0.01, 0.03), jitter(rng_, body, 10),
                          Texture::wood));
    const int doors = std::max(1, static_cast<int>(std::round(L / 0.5)));
    for (int i = 0; i < doors; ++i) {
      const double x = -L / 2 + (i + 0.5) * L / doors;
      o.parts.push_back(box(Vector3d(x, D / 2 + 0.005, H * 0.55), Vector3d(0.1, 0.02, 0.02), {60, 60, 64},
                            Texture::none, Material::shiny));
      o.parts.push_back(box(Vector3d(-L / 2 + (i + 1.0) * L / doors, D / 2 + 0.002, (H - 0.03) / 2),
                            Vector3d(0.006, 0.006, H - 0.1), {80, 80, 80}));
    }
    o.surfaces.push_back({Vector2d::Zero(), Vector2d(L - 0.08, D - 0.08), H, false});
    return o;
  }

  Object& shelf(std::size_t ri, const Eigen::Isometry3d& pose, double L, double D, double H, int levels) {
    Object& o = addObject("shelf", ObjectKind::furniture, scene_.rooms[ri].name, pose);
    const Rgb wood = woodColor();
    const double t = 0.025;
    o.parts.push_back(box(Vector3d(-L / 2 + t / 2, 0, H / 2), Vector3d(t, D, H), wood, Texture::wood));
    o.parts.push_back(box(Vector3d(L / 2 - t / 2, 0, H / 2), Vector3d(t, D, H), wood, Texture::wood));
    o.parts.push_back(box(Vector3d(0, -D / 2 + 0.005, H / 2), Vector3d(L - 2 * t, 0.01, H), jitter(rng_, wood, 15)));
    for (int i = 0; i <= levels; ++i) {
      const double z = 0.08 + i * (H - 0.08 - t) / levels;
      o.parts.push_back(box(Vector3d(0, 0, z + t / 2 - (i == 0 ? 0.0 : 0.0)), Vector3d(L - 2 * t, D, t), wood,
                            Texture::wood));
      if (i < levels || z + t < 1.6)
        o.surfaces.push_back({Vector2d(0, 0.02), Vector2d(L - 2 * t - 0.04, D - 0.06), z + t, false});
    }
    o.parts.push_back(box(Vector3d(0, 0, 0.04), Vector3d(L - 2 * t, D, 0.08), jitter(rng_, wood, 10)));
    return o;
  }

  Object& sofa(std::size_t ri, const Eigen::Isometry3d& pose, double L, double D) {
    Object& o = addObject("sofa", ObjectKind::furniture, scene_.rooms[ri].name, pose);
    static const std::array<Rgb, 4> fabrics = {{{70, 90, 120}, {120, 120, 118}, {140, 60, 55}, {80, 110, 80}}};
    const Rgb fabric = jitter(rng_, fabrics[rng_.index(fabrics.size())], 10);
    o.parts.push_back(box(Vector3d(0, 0.05, 0.21), Vector3d(L - 0.3, D - 0.1, 0.42), fabric, Texture::fabric));
    o.parts.push_back(box(Vector3d(0, -D / 2 + 0.1, 0.42), Vector3d(L, 0.2, 0.84), fabric, Texture::fabric));
    for (int s : {-1, 1})
      o.parts.push_back(box(Vector3d(s * (L / 2 - 0.075), 0.05, 0.31), Vector3d(0.15, D - 0.1, 0.62),
                            jitter(rng_, fabric, 6), Texture::fabric));
    const double cw = (L - 0.3) / 2;  // two seat cushions between the arms
    for (int s : {-1, 1}) {
      o.parts.push_back(box(Vector3d(s * cw / 2, 0.08, 0.45), Vector3d(cw - 0.01, D - 0.35, 0.06),
                            jitter(rng_, fabric, 8), Texture::fabric));
      o.surfaces.push_back({Vector2d(s * cw / 2, 0.1), Vector2d(cw - 0.12, D - 0.5), 0.48, false});
    }
    return o;
  }

  Object& bed(std::size_t ri, const Eigen::Isometry3d& pose, double W, double Lb) {
    // Local x along the headboard wall (width W), +y along the bed's length Lb.
    Object& o = addObject("bed", ObjectKind::furniture, scene_.rooms[ri].name, pose);
    const Rgb wood = woodColor();
    o.parts.push_back(box(Vector3d(0, 0, 0.15), Vector3d(W, Lb, 0.3), wood, Texture::wood));
    o.parts.push_back(box(Vector3d(0, -Lb / 2 + 0.04, 0.5), Vector3d(W, 0.08, 1.0), wood, Texture::wood));
    static const std::array<Rgb, 4> sheets = {{{235, 235, 240}, {180, 200, 225}, {210, 190, 170}, {200, 170, 190}}};
    const Rgb sheet = jitter(rng_, sheets[rng_.index(sheets.size())], 6);
    o.parts.push_back(box(Vector3d(0, 0.04, 0.41), Vector3d(W - 0.04, Lb - 0.1, 0.22), sheet, Texture::fabric));
    for (int s : {-1, 1})
      o.parts.push_back(box(Vector3d(s * W / 4, -Lb / 2 + 0.3, 0.56), Vector3d(W / 2 - 0.12, 0.35, 0.1),
                            {245, 245, 245}, Texture::fabric));
    o.surfaces.push_back({Vector2d(0, 0.3), Vector2d(W - 0.3, Lb - 0.9), 0.52, false});
    return o;
  }

  Object& chair(std::size_t ri, const Eigen::Isometry3d& pose, Rgb wood) {
    Object& o = addObject("chair", ObjectKind::furniture, scene_.rooms[ri].name, pose);
    const double s = 0.44;
    o.parts.push_back(box(Vector3d(0, 0, 0.45), Vector3d(s, s, 0.04), wood, Texture::wood));
    for (int sx : {-1, 1})
      for (int sy : {-1, 1})
        o.parts.push_back(box(Vector3d(sx * (s / 2 - 0.03), sy * (s / 2 - 0.03), 0.215), Vector3d(0.04, 0.04, 0.43), wood));
    o.parts.push_back(box(Vector3d(0, -s / 2 + 0.02, 0.7), Vector3d(s, 0.04, 0.46), wood, Texture::wood));
    return o;
  }

  // Chairs around a table at pose `tp` (length L along local x, depth D).
  void chairsAround(std::size_t ri, const Eigen::Isometry3d& tp, double L, double D, int count) {
    const Rgb wood = woodColor();
    struct Slot {
      double x, y, yaw;
    };
    std::vector<Slot> slots = {{-L / 4, -D / 2 - 0.15, 0.0}, {L / 4, D / 2 + 0.15, M_PI},
                               {L / 4, -D / 2 - 0.15, 0.0}, {-L / 4, D / 2 + 0.15, M_PI}};
    const Room& room = scene_.rooms[ri];
    for (int i = 0; i < count && i < static_cast<int>(slots.size()); ++i) {
      // Chair local +y faces the table: back at -y.
      const Eigen::Isometry3d pose = tp * yawPose(Vector3d(slots[i].x, slots[i].y, 0), slots[i].yaw);
      const Vector2d c = pose.translation().head<2>();
      if (c.x() < room.min.x() + 0.3 || c.x() > room.max.x() - 0.3 || c.y() < room.min.y() + 0.3 ||
          c.y() > room.max.y() - 0.3)
        continue;
      chair(ri, pose, wood);
    }
  }

  void kitchenCounter(std::size_t ri, const Eigen::Isometry3d& pose, double L) {
    const double D = 0.62, H = 0.9, top = 0.04;
    Object& o = addObject("kitchen counter", ObjectKind::furniture, scene_.rooms[ri].name, pose);
    const Rgb body = rng_.chance(0.5) ? jitter(rng_, {238, 238, 232}, 5) : jitter(rng_, {70, 90, 110}, 10);
    const Rgb stone = rng_.chance(0.5) ? jitter(rng_, {60, 60, 62}, 6) : jitter(rng_, {210, 205, 195}, 8);
    const double sw = 0.52, sd = 0.4, depth = 0.2;  // sink opening and basin depth
    const double sx = rng_.uniform(-L / 2 + 0.5, L / 2 - 0.5);
    const double sy = 0.02;
    // Cabinet body: full height beside the sink, only up to the basin's bottom under it, with an
    // apron in front and behind the basin.
    auto body_box = [&](double x0, double x1, double z1) {
      o.parts.push_back(box(Vector3d((x0 + x1) / 2, -0.02, z1 / 2), Vector3d(x1 - x0, D - 0.04, z1), body));
    };
    body_box(-L / 2, sx - sw / 2, H - top);
    body_box(sx + sw / 2, L / 2, H - top);
    body_box(sx - sw / 2, sx + sw / 2, H - depth);
    const double apron_h = depth - top;
    o.parts.push_back(box(Vector3d(sx, D / 2 - 0.05, H - depth + apron_h / 2), Vector3d(sw, 0.02, apron_h), body));
    o.parts.push_back(box(Vector3d(sx, -D / 2 + 0.01, H - depth + apron_h / 2), Vector3d(sw, 0.02, apron_h), body));
    auto slab = [&](double x0, double x1, double y0, double y1) {
      if (x1 - x0 < 1e-3 || y1 - y0 < 1e-3) return;
      o.parts.push_back(box(Vector3d((x0 + x1) / 2, (y0 + y1) / 2, H - top / 2), Vector3d(x1 - x0, y1 - y0, top),
                            stone, Texture::none));
    };
    slab(-L / 2, sx - sw / 2, -D / 2, D / 2);
    slab(sx + sw / 2, L / 2, -D / 2, D / 2);
    slab(sx - sw / 2, sx + sw / 2, -D / 2, sy - sd / 2);
    slab(sx - sw / 2, sx + sw / 2, sy + sd / 2, D / 2);
    const int doors = std::max(2, static_cast<int>(std::round(L / 0.6)));
    for (int i = 0; i < doors; ++i) {
      o.parts.push_back(box(Vector3d(-L / 2 + (i + 0.5) * L / doors, D / 2 - 0.03, H - 0.15),
                            Vector3d(0.14, 0.02, 0.015), {150, 150, 155}, Texture::none, Material::shiny));
      if (i > 0)
        o.parts.push_back(box(Vector3d(-L / 2 + i * L / doors, D / 2 - 0.038, (H - top) / 2),
                              Vector3d(0.006, 0.006, H - 0.12), {90, 90, 90}));
    }
    const double left_w = sx - sw / 2 + L / 2 - 0.08, right_w = L / 2 - sx - sw / 2 - 0.08;
    if (left_w > 0.15)
      o.surfaces.push_back({Vector2d(-L / 2 + 0.04 + left_w / 2, 0.04), Vector2d(left_w, D - 0.16), H, false});
    if (right_w > 0.15)
      o.surfaces.push_back({Vector2d(sx + sw / 2 + 0.04 + right_w / 2, 0.04), Vector2d(right_w, D - 0.16), H, false});
    const std::uint16_t counter_id = o.id;
    // The sink: a steel basin hanging in the opening, plus a tap behind it.
    Object& sink = addObject("sink", ObjectKind::receptacle, scene_.rooms[ri].name,
                             pose * yawPose(Vector3d(sx, sy, H - depth), 0.0));
    sink.color_name = "";
    sink.support_id = counter_id;
    sink.parts.push_back(makePart(Shape::open_box, Vector3d(0, 0, depth / 2), Vector3d(sw, sd, depth),
                                  {175, 178, 182}, Texture::none, Material::shiny, 0.0, 0.012));
    sink.parts.push_back(makePart(Shape::cylinder, Vector3d(0, -sd / 2 - 0.05, depth + 0.14), Vector3d(0.03, 0.03, 0.28),
                                  {190, 190, 195}, Texture::none, Material::shiny));
    sink.parts.push_back(box(Vector3d(0, -sd / 2 + 0.02, depth + 0.27), Vector3d(0.025, 0.16, 0.025), {190, 190, 195},
                             Texture::none, Material::shiny));
    sink.surfaces.push_back({Vector2d::Zero(), Vector2d(sw - 0.06, sd - 0.06), 0.012, true});
  }

  void fridge(std::size_t ri, const Eigen::Isometry3d& pose) {
    Object& o = addObject("refrigerator", ObjectKind::furniture, scene_.rooms[ri].name, pose);
    const bool steel = rng_.chance(0.5);
    const Rgb c = steel ? Rgb{185, 188, 192} : Rgb{240, 240, 238};
    const Material m = steel ? Material::shiny : Material::matte;
    o.parts.push_back(box(Vector3d(0, 0, 0.9), Vector3d(0.7, 0.68, 1.8), c, Texture::none, m));
    o.parts.push_back(box(Vector3d(0, 0.345, 1.2), Vector3d(0.68, 0.01, 0.008), {90, 90, 95}));
    o.parts.push_back(box(Vector3d(0.28, 0.355, 1.45), Vector3d(0.025, 0.03, 0.35), {80, 80, 85}, Texture::none,
                          Material::shiny));
    o.parts.push_back(box(Vector3d(0.28, 0.355, 0.85), Vector3d(0.025, 0.03, 0.3), {80, 80, 85}, Texture::none,
                          Material::shiny));
  }

  void tvStand(std::size_t ri, const Eigen::Isometry3d& pose, double L) {
    Object& stand = cabinet(ri, "tv stand", pose, L, 0.4, 0.5);
    const std::uint16_t sid = stand.id;
    stand.surfaces.back().size.x() = L / 2 - 0.5;  // leave the TV's middle
    stand.surfaces.back().center.x() = -L / 4 - 0.25;
    Object& tv = addObject("tv", ObjectKind::furniture, scene_.rooms[ri].name, pose * yawPose(Vector3d(0, -0.05, 0.5), 0));
    tv.support_id = sid;
    tv.parts.push_back(box(Vector3d(0, 0, 0.02), Vector3d(0.3, 0.2, 0.04), {30, 30, 32}, Texture::none, Material::dark));
    tv.parts.push_back(box(Vector3d(0, 0, 0.1), Vector3d(0.05, 0.04, 0.16), {30, 30, 32}, Texture::none, Material::dark));
    tv.parts.push_back(box(Vector3d(0, 0, 0.5), Vector3d(std::min(1.2, L - 0.2), 0.05, 0.65), {18, 18, 22},
                           Texture::none, Material::shiny));
  }

  // Small receptacle standing on the floor (bin, basket, box) against a wall.
  void floorReceptacle(std::size_t ri, const std::string& kind) {
    SmallThing t = makeReceptacle(kind);
    const double L = 2 * t.radius;
    auto pose = placeAgainstWall(ri, L, L, 0.5);
    if (!pose) return;
    Object& o = addObject(t.label, ObjectKind::receptacle, scene_.rooms[ri].name, *pose * yawPose(Vector3d::Zero(), rng_.uniform(-0.3, 0.3)));
    o.parts = t.parts;
    o.color_name = t.color_name;
    addReceptacleSurface(o);
  }

  static void addReceptacleSurface(Object& o) {
    const Part& p = o.parts.front();
    if (p.shape == Shape::tube) {
      const double d = (std::max(p.size.x(), p.size.y()) - 2 * p.wall) / std::sqrt(2.0);
      o.surfaces.push_back({p.center.head<2>(), Vector2d(d, d), p.center.z() - p.size.z() / 2 + p.wall, true});
    } else {
      o.surfaces.push_back({p.center.head<2>(), p.size.head<2>() - Vector2d(2 * p.wall, 2 * p.wall),
                            p.center.z() - p.size.z() / 2 + p.wall, true});
    }
  }

  // ---------------------------------------------------------------- small things
  NamedColor pickColor(std::initializer_list<const char*> names) {
    std::vector<const char*> v(names);
    return colorNamed(v[rng_.index(v.size())]);
  }

  static Material materialFor(const std::string& color_name, Material otherwise = Material::matte) {
    return color_name == "black" ? Material::dark : otherwise;
  }

  SmallThing makeReceptacle(const std::string& kind) {
    SmallThing t;
    t.kind = ObjectKind::receptacle;
    if (kind == "bin") {
      const NamedColor c = pickColor({"grey", "white", "black", "blue", "green"});
      const double d = rng_.uniform(0.28, 0.34), h = rng_.uniform(0.38, 0.45);
      t = {"trash can", ObjectKind::receptacle,
           {makePart(Shape::tube, Vector3d(0, 0, h / 2), Vector3d(d, d, h), c.rgb, Texture::none,
                     materialFor(c.name), 0, 0.012)},
           d / 2, c.name};
    } else if (kind == "basket") {
      const NamedColor c = pickColor({"brown", "white", "grey"});
      const double L = rng_.uniform(0.38, 0.46), W = rng_.uniform(0.28, 0.34), h = rng_.uniform(0.2, 0.26);
      t = {"basket", ObjectKind::receptacle,
           {makePart(Shape::open_box, Vector3d(0, 0, h / 2), Vector3d(L, W, h), c.rgb, Texture::fabric,
                     Material::matte, 0, 0.015)},
           0.5 * std::hypot(L, W), c.name};
    } else if (kind == "box") {
      const double L = rng_.uniform(0.32, 0.4), W = rng_.uniform(0.26, 0.32), h = rng_.uniform(0.18, 0.24);
      t = {"box", ObjectKind::receptacle,
           {makePart(Shape::open_box, Vector3d(0, 0, h / 2), Vector3d(L, W, h), jitter(rng_, {176, 136, 92}, 8),
                     Texture::none, Material::matte, 0, 0.008)},
           0.5 * std::hypot(L, W), "brown"};
    } else if (kind == "bowl") {
      const NamedColor c = pickColor({"white", "blue", "green", "red", "yellow"});
      const double d = rng_.uniform(0.18, 0.23), h = rng_.uniform(0.07, 0.09);
      t = {"bowl", ObjectKind::receptacle,
           {makePart(Shape::tube, Vector3d(0, 0, h / 2), Vector3d(d, d, h), c.rgb, Texture::none,
                     materialFor(c.name), 0, 0.008)},
           d / 2, c.name};
    } else {  // tray
      const NamedColor c = pickColor({"black", "white", "brown", "grey"});
      const double L = rng_.uniform(0.36, 0.42), W = rng_.uniform(0.26, 0.3);
      t = {"tray", ObjectKind::receptacle,
           {makePart(Shape::open_box, Vector3d(0, 0, 0.015), Vector3d(L, W, 0.03), c.rgb, Texture::none,
                     materialFor(c.name), 0, 0.008)},
           0.5 * std::hypot(L, W), c.name};
    }
    return t;
  }

  SmallThing makeGraspable(const std::string& kind) {
    SmallThing t;
    t.kind = ObjectKind::graspable;
    t.label = kind;
    auto add = [&](Part p) { t.parts.push_back(p); };
    if (kind == "mug") {
      const NamedColor c = pickColor({"red", "blue", "green", "yellow", "white", "black", "orange", "purple"});
      t.color_name = c.name;
      add(makePart(Shape::cylinder, Vector3d(0, 0, 0.0475), Vector3d(0.08, 0.08, 0.095), c.rgb, Texture::none,
                   materialFor(c.name)));
      add(box(Vector3d(0.048, 0, 0.05), Vector3d(0.02, 0.012, 0.06), c.rgb, Texture::none, materialFor(c.name)));
      t.radius = 0.06;
    } else if (kind == "cup") {
      const NamedColor c = pickColor({"white", "red", "blue", "yellow", "green"});
      t.color_name = c.name;
      add(makePart(Shape::tube, Vector3d(0, 0, 0.055), Vector3d(0.075, 0.075, 0.11), c.rgb, Texture::none,
                   materialFor(c.name), 0, 0.004));
      t.radius = 0.045;
    } else if (kind == "bottle") {
      const NamedColor c = pickColor({"green", "blue", "white", "orange", "red"});
      t.color_name = c.name;
      const Material m = rng_.chance(0.4) ? Material::shiny : Material::matte;
      add(makePart(Shape::cylinder, Vector3d(0, 0, 0.09), Vector3d(0.07, 0.07, 0.18), c.rgb, Texture::none, m));
      add(makePart(Shape::cylinder, Vector3d(0, 0, 0.21), Vector3d(0.032, 0.032, 0.06), c.rgb, Texture::none, m));
      add(makePart(Shape::cylinder, Vector3d(0, 0, 0.25), Vector3d(0.034, 0.034, 0.02), {240, 240, 240}));
      t.radius = 0.045;
    } else if (kind == "can") {
      const NamedColor c = pickColor({"red", "blue", "green", "silver", "yellow"});
      t.color_name = std::string(c.name) == "grey" ? "silver" : c.name;
      const Rgb rgb = t.color_name == "silver" ? Rgb{190, 192, 196} : c.rgb;
      add(makePart(Shape::cylinder, Vector3d(0, 0, 0.061), Vector3d(0.066, 0.066, 0.122), rgb, Texture::none,
                   Material::shiny));
      t.radius = 0.04;
    } else if (kind == "apple") {
      const NamedColor c = pickColor({"red", "green"});
      t.color_name = c.name;
      add(makePart(Shape::sphere, Vector3d(0, 0, 0.039), Vector3d(0.08, 0.08, 0.078), jitter(rng_, c.rgb, 10)));
      add(makePart(Shape::cylinder, Vector3d(0, 0, 0.082), Vector3d(0.006, 0.006, 0.015), {90, 60, 30}));
      t.radius = 0.045;
    } else if (kind == "banana") {
      t.color_name = "yellow";
      add(makePart(Shape::sphere, Vector3d(0, 0, 0.02), Vector3d(0.19, 0.042, 0.04), {232, 205, 60}));
      add(makePart(Shape::sphere, Vector3d(0.06, 0.012, 0.021), Vector3d(0.09, 0.04, 0.036), {225, 200, 60}, Texture::none,
                   Material::matte, 0.35));
      t.radius = 0.1;
    } else if (kind == "toy") {
      const NamedColor c = pickColor({"pink", "orange", "purple", "brown", "green"});
      t.color_name = c.name;
      add(box(Vector3d(0, 0, 0.04), Vector3d(0.08, 0.06, 0.08), c.rgb, Texture::fabric));
      add(makePart(Shape::sphere, Vector3d(0, 0, 0.11), Vector3d(0.065, 0.065, 0.065), jitter(rng_, c.rgb, 10),
                   Texture::fabric));
      t.radius = 0.055;
    } else if (kind == "remote") {
      t.color_name = "black";
      add(box(Vector3d(0, 0, 0.011), Vector3d(0.05, 0.17, 0.022), {30, 30, 33}, Texture::none, Material::dark));
      add(box(Vector3d(0, 0.06, 0.0225), Vector3d(0.012, 0.012, 0.003), {200, 40, 40}));
      t.radius = 0.09;
    } else if (kind == "sponge") {
      const NamedColor c = pickColor({"yellow", "green", "pink"});
      t.color_name = c.name;
      add(box(Vector3d(0, 0, 0.015), Vector3d(0.1, 0.068, 0.03), c.rgb, Texture::fabric));
      t.radius = 0.065;
    } else if (kind == "small box") {
      const NamedColor c = pickColor({"white", "red", "blue", "orange"});
      t.color_name = c.name;
      add(box(Vector3d(0, 0, 0.035), Vector3d(0.08, 0.12, 0.07), c.rgb));
      t.radius = 0.075;
    } else {  // book
      const NamedColor c = pickColor({"red", "blue", "green", "black", "yellow", "brown", "white"});
      t.label = "book";
      t.color_name = c.name;
      const double w = rng_.uniform(0.14, 0.17), l = rng_.uniform(0.2, 0.24), h = rng_.uniform(0.02, 0.035);
      add(box(Vector3d(0, 0, h / 2), Vector3d(w, l, h), c.rgb, Texture::none, materialFor(c.name)));
      add(box(Vector3d(0.004, 0, h / 2), Vector3d(w - 0.006, l - 0.01, h - 0.006), {240, 236, 220}, Texture::pages));
      t.radius = 0.5 * std::hypot(w, l);
    }
    return t;
  }

  struct Placed {
    std::uint16_t support;
    int surface;
    Vector2d xy;  // surface-local
    double radius;
  };

  /// Try to put `thing` on surface `si` of object `support_id`. Returns the new object's id or 0.
  std::uint16_t putOn(std::uint16_t support_id, int si, const SmallThing& thing, int tries = 30) {
    const Object* sup = scene_.find(support_id);
    const Surface s = sup->surfaces[static_cast<std::size_t>(si)];
    const Eigen::Isometry3d T_sup = sup->T_world_object;
    const std::string room = sup->room;
    const double r = thing.radius;
    if (s.size.x() < 2 * r || s.size.y() < 2 * r) return 0;
    for (int i = 0; i < tries; ++i) {
      const Vector2d q(s.center.x() + rng_.uniform(-s.size.x() / 2 + r, s.size.x() / 2 - r),
                       s.center.y() + rng_.uniform(-s.size.y() / 2 + r, s.size.y() / 2 - r));
      bool clash = false;
      for (const auto& p : placed_)
        if (p.support == support_id && p.surface == si && (p.xy - q).norm() < p.radius + r + 0.03) clash = true;
      if (clash) continue;
      placed_.push_back({support_id, si, q, r});
      const double yaw = rng_.uniform(-M_PI, M_PI);
      Object& o = addObject(thing.label, thing.kind, room, T_sup * yawPose(Vector3d(q.x(), q.y(), s.z), yaw));
      o.parts = thing.parts;
      o.color_name = thing.color_name;
      o.support_id = support_id;
      if (thing.kind == ObjectKind::receptacle) addReceptacleSurface(o);
      return o.id;
    }
    return 0;
  }

  // ---------------------------------------------------------------- rooms
  void furnishRoom(std::size_t ri) {
    const std::string name = scene_.rooms[ri].name;
    if (name == "living room") {
      const double L = rng_.uniform(1.8, 2.2);
      if (auto p = placeAgainstWall(ri, L, 0.88, 1.1)) {
        sofa(ri, *p, L, 0.88);
        // Coffee table in front of the sofa.
        const Eigen::Isometry3d tp = *p * yawPose(Vector3d(0, 0.44 + 0.45 + 0.3, 0), 0);
        const Vector2d c = tp.translation().head<2>();
        const Rect fp = footprint(c, 1.0, 0.55, std::atan2(tp.linear()(1, 0), tp.linear()(0, 0)));
        if (fits(ri, fp, fp)) {
          layoutFor(ri).solids.push_back(fp);
          table(ri, "coffee table", tp, 1.0, 0.55, 0.45);
        }
      }
      if (auto p = placeAgainstWall(ri, rng_.uniform(0.8, 1.1), 0.36, 0.7)) {
        shelf(ri, *p, std::abs(0.0) + 0.95, 0.36, rng_.uniform(1.2, 1.8), 4);
      }
      if (auto p = placeAgainstWall(ri, 1.5, 0.42, 0.7)) tvStand(ri, *p, 1.5);
      floorReceptacle(ri, "basket");
    } else if (name == "kitchen") {
      const double L = rng_.uniform(2.0, 2.8);
      if (auto p = placeAgainstWall(ri, L, 0.62, 0.9, 200)) kitchenCounter(ri, *p, L);
      if (auto p = placeAgainstWall(ri, 0.7, 0.68, 0.8)) fridge(ri, *p);
      const double tl = rng_.uniform(1.1, 1.4), td = rng_.uniform(0.7, 0.85);
      if (auto p = placeInMiddle(ri, tl, td, 0.7)) {
        table(ri, "dining table", *p, tl, td, 0.75);
        chairsAround(ri, *p, tl, td, 2);
      }
      floorReceptacle(ri, "bin");
    } else if (name.find("bedroom") != std::string::npos) {
      const double W = rng_.uniform(1.4, 1.6), Lb = 2.0;
      if (auto p = placeAgainstWall(ri, W, Lb, 0.6, 200)) bed(ri, (*p) * yawPose(Vector3d::Zero(), 0), W, Lb);
      if (auto p = placeAgainstWall(ri, 0.45, 0.4, 0.6)) cabinet(ri, "nightstand", *p, 0.45, 0.4, 0.55);
      if (auto p = placeAgainstWall(ri, 1.2, 0.5, 0.8)) cabinet(ri, "dresser", *p, 1.2, 0.5, 0.8);
      floorReceptacle(ri, "box");
    } else if (name == "dining room") {
      const double tl = rng_.uniform(1.4, 1.8), td = rng_.uniform(0.8, 0.95);
      if (auto p = placeInMiddle(ri, tl, td, 0.75)) {
        table(ri, "dining table", *p, tl, td, 0.75);
        chairsAround(ri, *p, tl, td, 4);
      }
      if (auto p = placeAgainstWall(ri, 1.4, 0.45, 0.7)) cabinet(ri, "cabinet", *p, 1.4, 0.45, 0.85);
      if (auto p = placeAgainstWall(ri, 0.9, 0.36, 0.7)) shelf(ri, *p, 0.9, 0.36, 1.5, 4);
      floorReceptacle(ri, "basket");
    } else {  // office
      if (auto p = placeAgainstWall(ri, 1.3, 0.65, 0.9)) {
        table(ri, "desk", *p, 1.3, 0.65, 0.74);
        const Eigen::Isometry3d cp = *p * yawPose(Vector3d(0, 0.5, 0), M_PI);
        chair(ri, cp, woodColor());
      }
      if (auto p = placeAgainstWall(ri, 0.9, 0.36, 0.7)) shelf(ri, *p, 0.9, 0.36, 1.8, 5);
      if (auto p = placeAgainstWall(ri, 0.8, 0.5, 0.7)) cabinet(ri, "cabinet", *p, 0.8, 0.5, 0.7);
      floorReceptacle(ri, "bin");
    }
  }

  void placeSmallThings() {
    // Receptacles that stand on furniture first: a bowl and a tray on tables / counters.
    std::vector<std::pair<std::uint16_t, int>> surfaces;
    for (const auto& o : scene_.objects) {
      if (o.kind != ObjectKind::furniture) continue;
      for (std::size_t i = 0; i < o.surfaces.size(); ++i) {
        const double z = o.surfaces[i].z + o.T_world_object.translation().z();
        if (z > 1.3) continue;
        surfaces.push_back({o.id, static_cast<int>(i)});
      }
    }
    auto isTableLike = [&](std::uint16_t id) {
      const std::string& l = scene_.find(id)->label;
      return l == "dining table" || l == "coffee table" || l == "kitchen counter" || l == "desk";
    };
    std::vector<std::pair<std::uint16_t, int>> tables;
    for (const auto& s : surfaces)
      if (isTableLike(s.first)) tables.push_back(s);
    if (!tables.empty()) {
      const int bowls = 1 + (rng_.chance(0.5) ? 1 : 0);
      for (int i = 0; i < bowls; ++i) {
        const auto& s = tables[rng_.index(tables.size())];
        putOn(s.first, s.second, makeReceptacle("bowl"));
      }
      const auto& s = tables[rng_.index(tables.size())];
      putOn(s.first, s.second, makeReceptacle("tray"));
    }
    static const std::array<const char*, 11> kinds = {"mug", "cup", "bottle", "can", "apple", "banana",
                                                      "toy", "remote", "sponge", "small box", "book"};
    for (const auto& [id, si] : surfaces) {
      const Object* sup = scene_.find(id);
      const Surface s = sup->surfaces[static_cast<std::size_t>(si)];
      const std::string sup_label = sup->label;  // putOn grows scene_.objects: no pointers across it
      const double area = s.size.x() * s.size.y();
      const double mean = options_.clutter * std::clamp(area * 3.0, 0.6, 3.0);
      int n = static_cast<int>(mean + rng_.uniform());
      for (int i = 0; i < n; ++i) {
        std::string kind = kinds[rng_.index(kinds.size())];
        if (sup_label == "kitchen counter" && rng_.chance(0.4)) kind = rng_.chance(0.5) ? "sponge" : "mug";
        if (sup_label == "shelf" && rng_.chance(0.4)) kind = "book";
        if (sup_label == "sofa" || sup_label == "bed") kind = rng_.chance(0.5) ? "remote" : (rng_.chance(0.5) ? "toy" : "book");
        putOn(id, si, makeGraspable(kind));
      }
    }
    // Distractors on purpose: at least two mugs of different colours.
    std::vector<std::string> mug_colors;
    for (const auto& o : scene_.objects)
      if (o.label == "mug") mug_colors.push_back(o.color_name);
    for (int guard = 0; guard < 20 && !tables.empty(); ++guard) {
      std::sort(mug_colors.begin(), mug_colors.end());
      const auto distinct = std::unique(mug_colors.begin(), mug_colors.end()) - mug_colors.begin();
      mug_colors.resize(static_cast<std::size_t>(distinct));
      if (mug_colors.size() >= 2) break;
      SmallThing mug = makeGraspable("mug");
      if (std::find(mug_colors.begin(), mug_colors.end(), mug.color_name) != mug_colors.end()) continue;
      const auto& s = tables[rng_.index(tables.size())];
      if (putOn(s.first, s.second, mug)) mug_colors.push_back(mug.color_name);
    }
    // Something already in a receptacle: an apple in a bowl, if there is one.
    std::uint16_t bowl_id = kNoInstance;
    for (const auto& o : scene_.objects)
      if (o.label == "bowl" && bowl_id == kNoInstance) bowl_id = o.id;
    if (bowl_id != kNoInstance) putOn(bowl_id, 0, makeGraspable("apple"), 5);
  }

  SceneOptions options_;
  Rng rng_;
  Scene scene_;
  std::uint16_t next_id_ = 1;
  std::vector<int> rooms_cell_;
  std::vector<RoomLayout> layouts_;
  std::vector<Placed> placed_;
  Rgb wall_rgb_;
  bool wall_rgb_set_ = false;
};

}  // namespace

Scene generateScene(const SceneOptions& options) {
  if (options.rooms < 1 || options.rooms > 6)
    throw Error(Code::invalid_argument, "rooms must be 1..6, got " + std::to_string(options.rooms), "rooms");
  if (!(options.clutter >= 0.0 && options.clutter <= 4.0))
    throw Error(Code::invalid_argument, "clutter must be 0..4", "clutter");
  return Generator(options).run();
}

}  // namespace okrobot::sim
