#include "engine/planning/lattice_planner.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <set>
#include <utility>

#include "engine/core/error.h"
#include "engine/planning/footprint.h"

namespace okrobot::planning {

namespace {

constexpr int kHeadings = LatticePlanner::kHeadings;
/// The lattice steps, counter-clockwise from +x: 16 headings 18-27 degrees apart.
constexpr int kSteps[kHeadings][2] = {{1, 0},  {2, 1},   {1, 1},   {1, 2},  {0, 1},  {-1, 2}, {-1, 1}, {-2, 1},
                                      {-1, 0}, {-2, -1}, {-1, -1}, {-1, -2}, {0, -1}, {1, -2}, {1, -1}, {2, -1}};
constexpr double kDriveSample = 0.025;  // metres between sampled poses of a straight move
constexpr double kTurnSample = 0.05;    // radians between sampled poses of a turn
/// The turns are checked at the corners: the base must turn within this of them (metres).
constexpr double kCornerTolerance = 0.02;
/// Cells of the blocked map: an obstacle the box meets where the base starts or parks (it blocks
/// turns, not straight moves), any other obstacle (it blocks both).
constexpr std::uint8_t kOwn = 1;
constexpr std::uint8_t kObstacle = 2;

PlanReason stopReason(const StopToken& stop) {
  return stop.reason() == StopReason::deadline ? PlanReason::timed_out : PlanReason::canceled;
}

}  // namespace

LatticePlanner::LatticePlanner(const mapping::ObstacleGrid& grid, const Eigen::AlignedBox2d& footprint,
                               const LatticeOptions& options, const std::vector<std::uint8_t>& subcells)
    : grid_(grid), options_(options), proximity_(GridView::cellsOf(grid), options.proximity) {
  if (footprint.isEmpty()) throw Error(Code::invalid_argument, "lattice planner: the footprint box is empty");
  if (!(options.margin_m >= 0) || !(options.turn_cost_m_per_rad >= 0) || !(options.reverse_cost_factor >= 0) ||
      options.max_expansions == 0)
    throw Error(Code::invalid_argument,
                "lattice planner: margin, turn and reverse costs must be >= 0, expansions > 0");
  if (options.subdivision < 1 || options.subdivision > 4)
    throw Error(Code::invalid_argument, "lattice planner: subdivision must be 1-4");
  if (!(options.disc_radius_m >= 0) || !(options.box_only_near_start_m >= 0))
    throw Error(Code::invalid_argument, "lattice planner: the disc radius and the box-only distance must be >= 0");
  lo_ = footprint.min() - Eigen::Vector2d::Constant(options.margin_m);
  hi_ = footprint.max() + Eigen::Vector2d::Constant(options.margin_m);
  disc_ = options.disc_radius_m > 0 ? options.disc_radius_m + options.margin_m : 0.0;
  sub_ = options.subdivision;
  width_ = grid.width * sub_;
  height_ = grid.height * sub_;
  if (!subcells.empty() && subcells.size() != static_cast<std::size_t>(width_) * height_)
    throw Error(Code::invalid_argument, "lattice planner: the obstacle subcells do not match the grid");
  res_ = grid.resolution / sub_;
  node_shift_ = sub_ % 2 == 1 ? 0.5 : 0.0;
  obstacles_.assign(static_cast<std::size_t>(width_) * height_, 0);
  for (int cj = 0; cj < grid_.height; ++cj)
    for (int ci = 0; ci < grid_.width; ++ci) {
      if (grid_.at(ci, cj) != mapping::CellState::obstacle) continue;
      // The marked subcells only, or the whole cell when none is (an obstacle the live map added).
      bool marked = false;
      for (int b = 0; b < sub_ && !subcells.empty(); ++b)
        for (int a = 0; a < sub_; ++a) marked = marked || subcells[index(ci * sub_ + a, cj * sub_ + b)];
      for (int b = 0; b < sub_; ++b)
        for (int a = 0; a < sub_; ++a) {
          const std::size_t k = index(ci * sub_ + a, cj * sub_ + b);
          if (!marked || subcells[k]) obstacles_[k] = kObstacle;
        }
    }
  const double res = res_;
  for (const auto& s : kSteps) {
    steps_.push_back({s[0], s[1]});
    angles_.push_back(std::atan2(s[1], s[0]));
  }
  // Cells (relative to the cell of the node the base starts on) that the box meets at any of
  // `poses` (relative to that node).
  const double reach = std::max(disc_, lo_.cwiseAbs().cwiseMax(hi_.cwiseAbs()).norm());
  auto sweptCells = [&](const std::vector<Pose2D>& poses, bool with_disc) {
    std::set<std::pair<int, int>> met;
    for (const Pose2D& p : poses) {
      const int i0 = static_cast<int>(std::floor((p.x - reach) / res + 0.5)) - 1;
      const int i1 = static_cast<int>(std::ceil((p.x + reach) / res - 0.5)) + 1;
      const int j0 = static_cast<int>(std::floor((p.y - reach) / res + 0.5)) - 1;
      const int j1 = static_cast<int>(std::ceil((p.y + reach) / res - 0.5)) + 1;
      for (int dj = j0; dj <= j1; ++dj)
        for (int di = i0; di <= i1; ++di)
          if (meets(res * Eigen::Vector2d(di - node_shift_, dj - node_shift_), {p.x, p.y}, p.yaw, with_disc))
            met.insert({di, dj});
    }
    std::vector<Offset> out;
    for (const auto& [di, dj] : met) out.push_back({di, dj});
    return out;
  };
  for (int h = 0; h < kHeadings; ++h) {
    const Eigen::Vector2d step = res * Eigen::Vector2d(steps_[h].di, steps_[h].dj);
    std::vector<Pose2D> poses;
    const int n = std::max(1, static_cast<int>(std::ceil(step.norm() / kDriveSample)));
    for (int s = 0; s <= n; ++s) poses.push_back({step.x() * s / n, step.y() * s / n, angles_[h]});
    forward_.push_back(sweptCells(poses, true));
    forward_box_.push_back(sweptCells(poses, false));
    for (Pose2D& p : poses) p.x = -p.x, p.y = -p.y;
    backward_.push_back(sweptCells(poses, true));
    backward_box_.push_back(sweptCells(poses, false));
    for (const int dir : {1, -1}) {
      const double to = angles_[(h + dir + kHeadings) % kHeadings];
      const double turn = angleDiff(to, angles_[h]);
      const int m = std::max(1, static_cast<int>(std::ceil(std::abs(turn) / kTurnSample)));
      std::vector<Pose2D> turning;
      for (int s = 0; s <= m; ++s) turning.push_back({0, 0, angles_[h] + turn * s / m});
      // The box alone: the disc is centred on the axis the base turns about, so a turn leaves it
      // where it was (a base whose disc lies in a cell's blur of the bed beside it can still turn).
      (dir > 0 ? left_ : right_).push_back(sweptCells(turning, false));
    }
  }
}

bool LatticePlanner::meets(const Eigen::Vector2d& cell_lo, const Eigen::Vector2d& at, double yaw,
                           bool with_disc) const {
  return cellMeetsBox(cell_lo, res_, at, yaw, lo_, hi_) ||
         (with_disc && disc_ > 0 && cellMeetsDisc(cell_lo, res_, at, disc_));
}

int LatticePlanner::nearestHeading(double yaw) const {
  int best = 0;
  for (int h = 1; h < kHeadings; ++h)
    if (std::abs(angleDiff(yaw, angles_[h])) < std::abs(angleDiff(yaw, angles_[best]))) best = h;
  return best;
}

bool LatticePlanner::poseMeets(const std::vector<std::uint8_t>& blocked, const Eigen::Vector2d& at, double yaw,
                               std::uint8_t blocking, bool with_disc) const {
  const double reach = std::max(disc_, lo_.cwiseAbs().cwiseMax(hi_.cwiseAbs()).norm());
  const Eigen::Vector2i c0 = cellOf(at - Eigen::Vector2d::Constant(reach));
  const Eigen::Vector2i c1 = cellOf(at + Eigen::Vector2d::Constant(reach));
  for (int j = std::max(c0.y(), 0); j <= std::min(c1.y(), height_ - 1); ++j)
    for (int i = std::max(c0.x(), 0); i <= std::min(c1.x(), width_ - 1); ++i)
      if (blocked[index(i, j)] >= blocking && meets(corner(i, j), at, yaw, with_disc)) return true;
  return false;
}

bool LatticePlanner::footprintMeets(const Pose2D& pose) const {
  return poseMeets(obstacles_, {pose.x, pose.y}, pose.yaw, kObstacle);
}

std::vector<std::uint8_t> LatticePlanner::blockedFor(const Pose2D& start, const Pose2D& goal) const {
  std::vector<std::uint8_t> blocked = obstacles_;
  // What the box meets where the base stands and where it parks (each at its own yaw and at its
  // lattice heading) blocks turns only.
  const double reach = std::max(disc_, lo_.cwiseAbs().cwiseMax(hi_.cwiseAbs()).norm());
  for (const auto& [at, yaws] :
       {std::pair{start, std::vector<double>{start.yaw, angles_[nearestHeading(start.yaw)]}},
        std::pair{goal, std::vector<double>{goal.yaw, angles_[nearestHeading(goal.yaw)]}}}) {
    const Eigen::Vector2d p(at.x, at.y);
    const Eigen::Vector2i c0 = cellOf(p - Eigen::Vector2d::Constant(reach));
    const Eigen::Vector2i c1 = cellOf(p + Eigen::Vector2d::Constant(reach));
    for (int j = std::max(c0.y(), 0); j <= std::min(c1.y(), height_ - 1); ++j)
      for (int i = std::max(c0.x(), 0); i <= std::min(c1.x(), width_ - 1); ++i)
        for (const double yaw : yaws)
          if (blocked[index(i, j)] && meets(corner(i, j), p, yaw)) blocked[index(i, j)] = kOwn;
  }
  return blocked;
}

bool LatticePlanner::movesClear(const std::vector<std::uint8_t>& blocked, int i, int j,
                                const std::vector<Offset>& swept, std::uint8_t blocking) const {
  for (const Offset& o : swept) {
    const int a = i + o.di, b = j + o.dj;
    if (!inside(a, b)) return false;  // off the map: nothing is known there
    if (blocked[index(a, b)] >= blocking) return false;
  }
  return true;
}

LatticePlanner::Search LatticePlanner::search(const std::vector<std::uint8_t>& blocked, std::size_t start_s,
                                              std::optional<std::size_t> goal_s, const StopToken* stop) const {
  Search out;
  const int w = width_;
  const std::size_t states = static_cast<std::size_t>(w) * height_ * kHeadings;
  Eigen::Vector2d goal_c = Eigen::Vector2d::Zero();
  if (goal_s) goal_c = node(static_cast<int>((*goal_s / kHeadings) % w), static_cast<int>(*goal_s / kHeadings / w));
  // Straight-line distance to the goal (every move costs at least its length): none to flood.
  auto heuristic = [&](int i, int j) { return goal_s ? (node(i, j) - goal_c).norm() : 0.0; };
  const double near_start = disc_ > 0 ? options_.box_only_near_start_m : 0.0;
  const Eigen::Vector2d start_c =
      node(static_cast<int>((start_s / kHeadings) % w), static_cast<int>(start_s / kHeadings / w));
  out.cost.assign(states, std::numeric_limits<float>::infinity());
  out.parent.assign(states, -1);
  out.closed.assign(states, 0);
  using Entry = std::pair<double, std::size_t>;  // (f, state)
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> open;
  out.cost[start_s] = 0;
  open.push({heuristic(static_cast<int>((start_s / kHeadings) % w), static_cast<int>(start_s / kHeadings / w)),
             start_s});
  const double res = res_;
  while (!open.empty()) {
    const std::size_t state = open.top().second;
    open.pop();
    if (out.closed[state]) continue;
    out.closed[state] = 1;
    ++out.expanded;
    if (goal_s && state == *goal_s) {
      out.found = true;
      break;
    }
    if (out.expanded >= options_.max_expansions) break;
    if (stop && out.expanded % options_.stop_check_interval == 0 && stop->stopRequested()) {
      out.reason = stopReason(*stop);
      return out;
    }
    const int k = static_cast<int>(state % kHeadings);
    const int i = static_cast<int>((state / kHeadings) % w), j = static_cast<int>(state / kHeadings / w);
    const double here = out.cost[state];
    auto relax = [&](int ni, int nj, int nk, double step_cost) {
      const std::size_t next = stateOf(ni, nj, nk);
      if (out.closed[next] || here + step_cost >= out.cost[next]) return;
      out.cost[next] = static_cast<float>(here + step_cost);
      out.parent[next] = static_cast<std::int32_t>(state);
      open.push({out.cost[next] + heuristic(ni, nj), next});
    };
    // A step along the heading (or back along it), onto a free cell.
    const double length = res * std::hypot(steps_[k].di, steps_[k].dj);
    const bool box_only = near_start > 0 && (node(i, j) - start_c).norm() < near_start;
    for (const int dir : {1, -1}) {
      if (dir < 0 && options_.reverse_cost_factor <= 0) break;
      const int ni = i + dir * steps_[k].di, nj = j + dir * steps_[k].dj;
      const auto& swept = box_only ? (dir > 0 ? forward_box_[k] : backward_box_[k]) : (dir > 0 ? forward_[k] : backward_[k]);
      if (!inside(ni, nj) || !free(ni, nj) || !movesClear(blocked, i, j, swept, kObstacle)) continue;
      const double factor = dir > 0 ? 1.0 : options_.reverse_cost_factor;
      const Eigen::Vector2i c = grid_.cellOf(node(ni, nj));
      relax(ni, nj, k, factor * length * (1.0 + proximity_.penalty(c.x(), c.y())));
    }
    // A turn in place to either neighbouring heading.
    for (const int dir : {1, -1}) {
      const int nk = (k + dir + kHeadings) % kHeadings;
      if (!movesClear(blocked, i, j, dir > 0 ? left_[k] : right_[k], kOwn)) continue;
      relax(i, j, nk, options_.turn_cost_m_per_rad * std::abs(angleDiff(angles_[nk], angles_[k])));
    }
  }
  return out;
}

std::vector<std::uint8_t> LatticePlanner::reachableCells(const Pose2D& start, const StopToken* stop) const {
  std::vector<std::uint8_t> out(grid_.cells.size(), 0);
  const Eigen::Vector2i s = nodeOf({start.x, start.y});
  if (!inside(s.x(), s.y())) return out;
  const std::vector<std::uint8_t> blocked = blockedFor(start, start);
  const std::size_t start_s = stateOf(s.x(), s.y(), nearestHeading(start.yaw));
  const Search found = search(blocked, start_s, std::nullopt, stop);
  for (std::size_t st = 0; st < found.closed.size(); ++st)
    if (found.closed[st]) {
      const int i = static_cast<int>((st / kHeadings) % width_), j = static_cast<int>(st / kHeadings / width_);
      const Eigen::Vector2i c = grid_.cellOf(node(i, j));
      if (grid_.inside(c.x(), c.y())) out[grid_.index(c.x(), c.y())] = 1;
    }
  return out;
}

BasePath LatticePlanner::plan(const Pose2D& start, const Pose2D& goal, const StopToken* stop) const {
  BasePath out;
  const Eigen::Vector2i s = nodeOf({start.x, start.y}), g = nodeOf({goal.x, goal.y});
  if (!inside(s.x(), s.y())) return out.reason = PlanReason::start_outside_grid, out;
  if (!inside(g.x(), g.y())) return out.reason = PlanReason::goal_outside_grid, out;
  if (!free(g.x(), g.y())) return out.reason = PlanReason::goal_blocked, out;
  const std::vector<std::uint8_t> blocked = blockedFor(start, goal);
  const int w = width_;
  const std::size_t start_s = stateOf(s.x(), s.y(), nearestHeading(start.yaw));
  const std::size_t goal_s = stateOf(g.x(), g.y(), nearestHeading(goal.yaw));
  const Search found = search(blocked, start_s, goal_s, stop);
  out.expanded = found.expanded;
  if (found.reason != PlanReason::ok) return out.reason = found.reason, out;
  if (!found.found) return out.reason = PlanReason::goal_unreachable, out;
  const auto& parent = found.parent;

  std::vector<std::size_t> chain;
  for (std::int64_t at = static_cast<std::int64_t>(goal_s); at >= 0; at = parent[static_cast<std::size_t>(at)])
    chain.push_back(static_cast<std::size_t>(at));
  std::reverse(chain.begin(), chain.end());
  out.cost = found.cost[goal_s];
  // Waypoints: the start, each cell where the base turns or changes direction between two
  // straight steps, the goal; per waypoint, the turn the search made there. A turn of more than
  // half a turn in one place would be driven the other way round by BaseController; the search
  // never needs one (its cost), but say so if it happens. Half a turn exactly it may make either
  // way round: `turns` says which.
  auto cellOfState = [&](std::size_t st) {
    return GridCell{static_cast<int>((st / kHeadings) % w), static_cast<int>(st / kHeadings / w)};
  };
  out.waypoints.push_back(start);
  out.backwards.push_back(0);
  out.turns.push_back(0);
  double turned = 0;
  int direction = 0;  // of the straight steps since the last waypoint: 1 forwards, -1 backwards, 0 none yet
  for (std::size_t n = 1; n < chain.size(); ++n) {
    const GridCell a = cellOfState(chain[n - 1]), b = cellOfState(chain[n]);
    const Eigen::Vector2i ca = grid_.cellOf(node(a.i, a.j));
    out.cells.push_back({ca.x(), ca.y()});
    if (a == b) {
      turned += angleDiff(angles_[chain[n] % kHeadings], angles_[chain[n - 1] % kHeadings]);
      continue;
    }
    const int k = static_cast<int>(chain[n] % kHeadings);
    const int step_dir = (b.i - a.i) * steps_[k].di + (b.j - a.j) * steps_[k].dj > 0 ? 1 : -1;
    if (std::abs(turned) > M_PI + 1e-6) {
      BasePath none;
      none.reason = PlanReason::goal_unreachable;
      return none;
    }
    if (direction == 0) {
      out.turns[0] = turned;  // at the start, before the first step
    } else if (std::abs(turned) > 1e-9 || step_dir != direction) {
      const Eigen::Vector2d c = node(a.i, a.j);
      out.waypoints.push_back({c.x(), c.y(), 0.0});
      out.backwards.push_back(direction < 0);
      out.turns.push_back(turned);
    }
    turned = 0;
    direction = step_dir;
  }
  const GridCell last = cellOfState(chain.back());
  const Eigen::Vector2i cl = grid_.cellOf(node(last.i, last.j));
  out.cells.push_back({cl.x(), cl.y()});
  out.cells.erase(std::unique(out.cells.begin(), out.cells.end()), out.cells.end());
  out.waypoints.push_back(goal);
  out.backwards.push_back(direction < 0);
  out.turns.push_back(turned);
  out.smoothed = out.cells;
  for (std::size_t k = 0; k + 1 < out.waypoints.size(); ++k) {
    const Pose2D &a = out.waypoints[k], &b = out.waypoints[k + 1];
    out.waypoints[k].yaw = out.backwards[k + 1] ? std::atan2(a.y - b.y, a.x - b.x) : std::atan2(b.y - a.y, b.x - a.x);
  }
  out.waypoints.back().yaw = goal.yaw;
  for (std::size_t k = 1; k < out.waypoints.size(); ++k) out.length_m += distance(out.waypoints[k - 1], out.waypoints[k]);
  out.waypoint_tolerance_m = kCornerTolerance;
  if (std::none_of(out.backwards.begin(), out.backwards.end(), [](std::uint8_t b) { return b != 0; }))
    out.backwards.clear();
  return out;
}

std::optional<Eigen::Vector2d> LatticePlanner::sweepHits(const std::vector<Pose2D>& waypoints, double start_yaw,
                                                         double min_turn_rad,
                                                         const std::vector<std::uint8_t>& backwards) const {
  if (waypoints.empty()) return std::nullopt;
  const std::vector<std::uint8_t> blocked =
      blockedFor({waypoints.front().x, waypoints.front().y, start_yaw}, waypoints.back());
  auto hitAt = [&](const Eigen::Vector2d& p, double yaw, std::uint8_t blocking,
                   bool with_disc = true) -> std::optional<Eigen::Vector2d> {
    if (!poseMeets(blocked, p, yaw, blocking, with_disc)) return std::nullopt;
    return p;
  };
  auto turn = [&](const Eigen::Vector2d& p, double from, double to) -> std::optional<Eigen::Vector2d> {
    const double by = angleDiff(to, from);
    if (std::abs(by) < min_turn_rad) return std::nullopt;
    const int m = std::max(1, static_cast<int>(std::ceil(std::abs(by) / kTurnSample)));
    for (int s = 0; s <= m; ++s)
      if (auto hit = hitAt(p, from + by * s / m, kOwn, false)) return hit;  // the box: the disc stays put
    return std::nullopt;
  };
  double yaw = start_yaw;
  for (std::size_t k = 0; k + 1 < waypoints.size(); ++k) {
    const Eigen::Vector2d a(waypoints[k].x, waypoints[k].y), b(waypoints[k + 1].x, waypoints[k + 1].y);
    if ((b - a).norm() < 1e-6) continue;
    const bool back = k + 1 < backwards.size() && backwards[k + 1];
    const double heading = back ? std::atan2(a.y() - b.y(), a.x() - b.x()) : std::atan2(b.y() - a.y(), b.x() - a.x());
    if (auto hit = turn(a, yaw, heading)) return hit;
    yaw = heading;
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / kDriveSample)));
    for (int s = 1; s <= n; ++s)
      if (auto hit = hitAt(a + (b - a) * (static_cast<double>(s) / n), heading, kObstacle)) return hit;
  }
  const Pose2D& last = waypoints.back();
  return turn({last.x, last.y}, yaw, last.yaw);
}

std::vector<std::uint8_t> obstacleSubcells(const mapping::ObstacleGrid& grid, const mapping::VoxelMap& voxels,
                                           int subdivision, double min_z, double max_z) {
  if (subdivision < 1) throw Error(Code::invalid_argument, "obstacle subcells: subdivision must be >= 1");
  const int w = grid.width * subdivision, h = grid.height * subdivision;
  std::vector<std::uint8_t> out(static_cast<std::size_t>(w) * h, 0);
  const double res = grid.resolution / subdivision;
  for (const mapping::Voxel& v : voxels.voxels) {
    if (v.position.z() < min_z || v.position.z() > max_z) continue;
    const int i = static_cast<int>(std::floor((v.position.x() - grid.origin.x()) / res));
    const int j = static_cast<int>(std::floor((v.position.y() - grid.origin.y()) / res));
    if (i >= 0 && j >= 0 && i < w && j < h) out[static_cast<std::size_t>(j) * w + i] = 1;
  }
  return out;
}

}  // namespace okrobot::planning
