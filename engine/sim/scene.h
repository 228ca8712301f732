#pragma once
/// Scene model of a synthetic home: rooms, walls, furniture, receptacles and graspable objects,
/// each made of a few primitive parts. Plain data plus const queries.
///
/// World frame: z up, the floor at z = 0, metres. Every object has a pose T_world_object whose
/// origin is the centre of the object's base (its lowest point) and whose parts are given in the
/// object frame. All queries are const and keep no state, so one Scene can be read from many threads
/// at once; a caller that moves objects (the simulated robot) must not do so while another thread
/// reads the same Scene (copy it, or guard it).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace okrobot::sim {

/// Instance id of a pixel that shows nothing (no object); real objects have ids >= 1.
inline constexpr std::uint16_t kNoInstance = 0;

/// 8-bit sRGB colour.
struct Rgb {
  std::uint8_t r = 200, g = 200, b = 200;
};

/// Primitive shape of a part. All shapes are upright in the part frame (local z up).
enum class Shape : std::uint8_t {
  box,       ///< solid box, full extents `size`
  cylinder,  ///< solid vertical cylinder, diameter size.x (size.y for an ellipse), height size.z
  sphere,    ///< ellipsoid with full extents `size` (a sphere when all equal)
  tube,      ///< open-top vertical cylinder (cup, bin, bowl): outer diameter size.x, height size.z,
             ///< side and bottom `wall` thick
  open_box,  ///< open-top box (basket, box, tray, sink basin): outer extents `size`, walls `wall` thick
};

/// How the LiDAR sees a surface (the sensor model drops depth on dark and shiny ones).
enum class Material : std::uint8_t {
  matte = 0,  ///< ordinary diffuse surface
  dark = 1,   ///< black / very dark: weak return, often missing depth
  shiny = 2,  ///< metal, glass, glossy: specular, often missing or wrong depth
};

/// Procedural texture applied on top of the colour (shading only, no effect on geometry).
enum class Texture : std::uint8_t { none = 0, wood, tiles, fabric, plaster, carpet, pages };

/// One primitive of an object, in the object frame.
struct Part {
  Shape shape = Shape::box;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< centre of the part's bounding box, object frame
  double yaw = 0.0;                                  ///< rotation about the object z axis, radians
  Eigen::Vector3d size = Eigen::Vector3d::Ones();    ///< full extents along the part's x, y, z
  double wall = 0.01;                                ///< wall thickness of tube / open_box
  Rgb color;
  Material material = Material::matte;
  Texture texture = Texture::none;
};

/// Role of an object in tasks.
enum class ObjectKind : std::uint8_t {
  structure,   ///< floor, wall, ceiling: never picked, never a receptacle
  furniture,   ///< tables, counters, shelves, sofa, bed, chairs, cabinets: support surfaces
  receptacle,  ///< sink, bin, basket, box, bowl, tray: things can be dropped in/on it
  graspable,   ///< sized for Stretch's gripper: mug, bottle, apple, book, ...
};

/// A horizontal rectangle in the object frame on which things can stand (table top, shelf level,
/// the inside bottom of a basket).
struct Surface {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();  ///< object frame x, y
  Eigen::Vector2d size = Eigen::Vector2d::Zero();    ///< usable extents along object x, y
  double z = 0.0;                                    ///< height above the object origin
  bool inside = false;  ///< the inner bottom of a receptacle (walls around it)
};

/// One thing in the home.
struct Object {
  std::uint16_t id = kNoInstance;  ///< instance id (unique, >= 1); the renderer writes it per pixel
  std::string label;               ///< ScanNet-200-style class name: "mug", "sink", "table", "wall"
  std::string color_name;          ///< the colour a person would say: "red", "blue", "" if none
  ObjectKind kind = ObjectKind::furniture;
  std::string room;                ///< name of the room it is in
  /// Object frame (origin at the centre of its base) to world.
  Eigen::Isometry3d T_world_object = Eigen::Isometry3d::Identity();
  std::vector<Part> parts;         ///< geometry, object frame
  std::vector<Surface> surfaces;   ///< where things can be placed, object frame
  std::uint16_t support_id = kNoInstance;  ///< the object it stands on; kNoInstance = the floor
};

/// An axis-aligned rectangular room (interior, without the walls' thickness).
struct Room {
  std::string name;                               ///< "kitchen", "living room", ...
  Eigen::Vector2d min = Eigen::Vector2d::Zero();  ///< interior corner, world x, y
  Eigen::Vector2d max = Eigen::Vector2d::Zero();  ///< opposite interior corner
  Eigen::Vector3d light = Eigen::Vector3d::Zero();  ///< ceiling light position (world)
};

/// An opening in a wall between two rooms.
struct Door {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();  ///< middle of the opening, world x, y
  bool wall_along_x = true;  ///< the wall runs along world x (so one walks through along y)
  double width = 0.9;        ///< opening width
};

/// World-axis-aligned box.
struct Aabb {
  Eigen::Vector3d min = Eigen::Vector3d::Constant(1e30);
  Eigen::Vector3d max = Eigen::Vector3d::Constant(-1e30);
  void extend(const Eigen::Vector3d& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  void extend(const Aabb& b) {
    min = min.cwiseMin(b.min);
    max = max.cwiseMax(b.max);
  }
  bool empty() const { return (max.array() < min.array()).any(); }
};

/// A whole home. A plain value: copy it to get an independent scene.
struct Scene {
  std::uint64_t seed = 0;      ///< generator seed it came from
  double wall_height = 2.5;    ///< ceiling height
  double wall_thickness = 0.1;
  std::vector<Room> rooms;
  std::vector<Door> doors;
  std::vector<Object> objects;  ///< ids are unique; order is stable

  /// The object with instance id `id`, or nullptr.
  const Object* find(std::uint16_t id) const;
  Object* find(std::uint16_t id);
  /// The room containing world point (x, y), or nullptr (inside a wall or outside the home).
  const Room* roomAt(const Eigen::Vector2d& xy) const;
  /// Bounding box of all rooms' interiors plus walls, z from 0 to wall_height.
  Aabb bounds() const;
};

/// World-space bounding box of one part of `object`.
Aabb partBounds(const Object& object, const Part& part);
/// World-space bounding box of an object.
Aabb objectBounds(const Object& object);

/// What lies under a point.
struct SurfaceHit {
  double z = 0.0;                         ///< world height of the surface
  std::uint16_t id = kNoInstance;         ///< object whose surface it is (the floor object's id for the floor)
  bool inside = false;                    ///< the point is over the inside bottom of a tube / open_box
};

/// Options of the free-space queries.
struct FreeSpaceQuery {
  double z_min = 0.02;  ///< ignore geometry entirely below this height (rugs, the floor itself)
  double z_max = 2.0;   ///< ignore geometry entirely above this height
  std::uint16_t ignore_id = kNoInstance;  ///< one object to ignore (e.g. the one the robot carries)
};

/// True when a disc of `radius` centred at world (x, y) lies on the floor of a room and no part of
/// any object (walls included) within [z_min, z_max] overlaps it. Used for "can the robot stand
/// here" and "can the camera be here". Exact for boxes (yawed rectangles) and round shapes.
bool isDiscFree(const Scene& scene, const Eigen::Vector2d& xy, double radius,
                const FreeSpaceQuery& query = {});

/// The highest upward-facing surface at or below world point `p` (the top of a table, the inner
/// bottom of a bowl, or the floor). nullopt outside every room. `ignore_id` skips one object.
std::optional<SurfaceHit> surfaceBelow(const Scene& scene, const Eigen::Vector3d& p,
                                       std::uint16_t ignore_id = kNoInstance);

/// Instance ids of the objects whose world bounding boxes overlap `box` (quick broad-phase for
/// collision checks), excluding structure when `include_structure` is false.
std::vector<std::uint16_t> objectsOverlapping(const Scene& scene, const Aabb& box,
                                              bool include_structure = false);

/// True when world point `p` lies inside the solid material of some part (walls of tubes and
/// open boxes count, their hollow inside does not). `ignore_id` skips one object.
bool pointInSolid(const Scene& scene, const Eigen::Vector3d& p, std::uint16_t ignore_id = kNoInstance);

/// The scene as JSON text (rooms, doors, objects with labels, colours, poses, world boxes, parts
/// and surfaces). `T_world_file` (the scan file's world = first camera, to scene world) is written
/// with it so ground truth can be compared with maps built from the scan.
std::string sceneToJson(const Scene& scene, const Eigen::Isometry3d& T_world_file);

/// Yaw-only pose helper: rotation `yaw` about z, then translation `xyz`.
Eigen::Isometry3d yawPose(const Eigen::Vector3d& xyz, double yaw);

}  // namespace okrobot::sim
