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

constexpr int kHeadings = 16;
/// The lattice steps, counter-clockwise from +x: 16 headings 18-27 degrees apart.
constexpr int kSteps[kHeadings][2] = {{1, 0},  {2, 1},   {1, 1},   {1, 2},  {0, 1},  {-1, 2}, {-1, 1}, {-2, 1},
                                      {-1, 0}, {-2, -1}, {-1, -1}, {-1, -2}, {0, -1}, {1, -2}, {1, -1}, {2, -1}};
constexpr double kDriveSample = 0.025;  // metres between sampled poses of a straight move
constexpr double kTurnSample = 0.05;    // radians between sampled poses of a turn
/// Cells of the blocked map: an obstacle the box meets where the base starts or parks (it blocks
/// turns, not straight moves), any other obstacle (it blocks both).
constexpr std::uint8_t kOwn = 1;
constexpr std::uint8_t kObstacle = 2;

GridView rawView(const mapping::ObstacleGrid& grid) {
  if (!(grid.resolution > 0) || grid.width <= 0 || grid.height <= 0 ||
      grid.cells.size() != static_cast<std::size_t>(grid.width) * grid.height)
    throw Error(Code::invalid_argument, "lattice planner: the grid's cells do not match its size");
  GridView view;
  view.width = grid.width;
  view.height = grid.height;
  view.resolution = grid.resolution;
  view.origin = grid.origin;
  view.states = grid.cells.data();
  return view;
}

PlanReason stopReason(const StopToken& stop) {
  return stop.reason() == StopReason::deadline ? PlanReason::timed_out : PlanReason::canceled;
}

}  // namespace

LatticePlanner::LatticePlanner(const mapping::ObstacleGrid& grid, const Eigen::AlignedBox2d& footprint,
                               const LatticeOptions& options)
    : grid_(grid), options_(options), proximity_(rawView(grid), options.proximity) {
  if (footprint.isEmpty()) throw Error(Code::invalid_argument, "lattice planner: the footprint box is empty");
  if (!(options.margin_m >= 0) || !(options.turn_cost_m_per_rad >= 0) || options.max_expansions == 0)
    throw Error(Code::invalid_argument, "lattice planner: margin and turn cost must be >= 0, expansions > 0");
  lo_ = footprint.min() - Eigen::Vector2d::Constant(options.margin_m);
  hi_ = footprint.max() + Eigen::Vector2d::Constant(options.margin_m);
  const double res = grid.resolution;
  for (const auto& s : kSteps) {
    steps_.push_back({s[0], s[1]});
    angles_.push_back(std::atan2(s[1], s[0]));
  }
  // Cells (relative to the cell whose centre the base starts on) that the box meets at any of
  // `poses` (relative to that centre).
  const double reach = lo_.cwiseAbs().cwiseMax(hi_.cwiseAbs()).norm();
  auto sweptCells = [&](const std::vector<Pose2D>& poses) {
    std::set<std::pair<int, int>> met;
    for (const Pose2D& p : poses) {
      const int i0 = static_cast<int>(std::floor((p.x - reach) / res + 0.5)) - 1;
      const int i1 = static_cast<int>(std::ceil((p.x + reach) / res - 0.5)) + 1;
      const int j0 = static_cast<int>(std::floor((p.y - reach) / res + 0.5)) - 1;
      const int j1 = static_cast<int>(std::ceil((p.y + reach) / res - 0.5)) + 1;
      for (int dj = j0; dj <= j1; ++dj)
        for (int di = i0; di <= i1; ++di)
          if (cellMeetsBox(res * Eigen::Vector2d(di - 0.5, dj - 0.5), res, {p.x, p.y}, p.yaw, lo_, hi_))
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
    forward_.push_back(sweptCells(poses));
    for (const int dir : {1, -1}) {
      const double to = angles_[(h + dir + kHeadings) % kHeadings];
      const double turn = angleDiff(to, angles_[h]);
      const int m = std::max(1, static_cast<int>(std::ceil(std::abs(turn) / kTurnSample)));
      std::vector<Pose2D> turning;
      for (int s = 0; s <= m; ++s) turning.push_back({0, 0, angles_[h] + turn * s / m});
      (dir > 0 ? left_ : right_).push_back(sweptCells(turning));
    }
  }
}

int LatticePlanner::nearestHeading(double yaw) const {
  int best = 0;
  for (int h = 1; h < kHeadings; ++h)
    if (std::abs(angleDiff(yaw, angles_[h])) < std::abs(angleDiff(yaw, angles_[best]))) best = h;
  return best;
}

bool LatticePlanner::poseMeets(const std::vector<std::uint8_t>& blocked, const Eigen::Vector2d& at, double yaw,
                               std::uint8_t blocking) const {
  const double res = grid_.resolution;
  const double reach = lo_.cwiseAbs().cwiseMax(hi_.cwiseAbs()).norm();
  const Eigen::Vector2i c0 = grid_.cellOf(at - Eigen::Vector2d::Constant(reach));
  const Eigen::Vector2i c1 = grid_.cellOf(at + Eigen::Vector2d::Constant(reach));
  for (int j = std::max(c0.y(), 0); j <= std::min(c1.y(), grid_.height - 1); ++j)
    for (int i = std::max(c0.x(), 0); i <= std::min(c1.x(), grid_.width - 1); ++i)
      if (blocked[grid_.index(i, j)] >= blocking &&
          cellMeetsBox(grid_.origin + res * Eigen::Vector2d(i, j), res, at, yaw, lo_, hi_))
        return true;
  return false;
}

std::vector<std::uint8_t> LatticePlanner::blockedFor(const Pose2D& start, const Pose2D& goal) const {
  std::vector<std::uint8_t> blocked(grid_.cells.size(), 0);
  for (std::size_t k = 0; k < blocked.size(); ++k)
    blocked[k] = grid_.cells[k] == mapping::CellState::obstacle ? kObstacle : 0;
  // What the box meets where the base stands and where it parks (each at its own yaw and at its
  // lattice heading) blocks turns only.
  const double res = grid_.resolution;
  const double reach = lo_.cwiseAbs().cwiseMax(hi_.cwiseAbs()).norm();
  for (const auto& [at, yaws] :
       {std::pair{start, std::vector<double>{start.yaw, angles_[nearestHeading(start.yaw)]}},
        std::pair{goal, std::vector<double>{goal.yaw, angles_[nearestHeading(goal.yaw)]}}}) {
    const Eigen::Vector2d p(at.x, at.y);
    const Eigen::Vector2i c0 = grid_.cellOf(p - Eigen::Vector2d::Constant(reach));
    const Eigen::Vector2i c1 = grid_.cellOf(p + Eigen::Vector2d::Constant(reach));
    for (int j = std::max(c0.y(), 0); j <= std::min(c1.y(), grid_.height - 1); ++j)
      for (int i = std::max(c0.x(), 0); i <= std::min(c1.x(), grid_.width - 1); ++i)
        for (const double yaw : yaws)
          if (blocked[grid_.index(i, j)] &&
              cellMeetsBox(grid_.origin + res * Eigen::Vector2d(i, j), res, p, yaw, lo_, hi_))
            blocked[grid_.index(i, j)] = kOwn;
  }
  return blocked;
}

bool LatticePlanner::movesClear(const std::vector<std::uint8_t>& blocked, int i, int j,
                                const std::vector<Offset>& swept, std::uint8_t blocking) const {
  for (const Offset& o : swept) {
    const int a = i + o.di, b = j + o.dj;
    if (!grid_.inside(a, b)) return false;  // off the map: nothing is known there
    if (blocked[grid_.index(a, b)] >= blocking) return false;
  }
  return true;
}

BasePath LatticePlanner::plan(const Pose2D& start, const Pose2D& goal, const StopToken* stop) const {
  BasePath out;
  const Eigen::Vector2i s = grid_.cellOf({start.x, start.y}), g = grid_.cellOf({goal.x, goal.y});
  if (!grid_.inside(s.x(), s.y())) return out.reason = PlanReason::start_outside_grid, out;
  if (!grid_.inside(g.x(), g.y())) return out.reason = PlanReason::goal_outside_grid, out;
  if (grid_.at(g.x(), g.y()) != mapping::CellState::free) return out.reason = PlanReason::goal_blocked, out;
  const std::vector<std::uint8_t> blocked = blockedFor(start, goal);
  const int w = grid_.width, h = grid_.height;
  const std::size_t states = static_cast<std::size_t>(w) * h * kHeadings;
  auto index = [&](int i, int j, int k) { return (static_cast<std::size_t>(j) * w + i) * kHeadings + k; };
  const int start_h = nearestHeading(start.yaw), goal_h = nearestHeading(goal.yaw);
  const std::size_t start_s = index(s.x(), s.y(), start_h), goal_s = index(g.x(), g.y(), goal_h);
  const Eigen::Vector2d goal_c = grid_.center(g.x(), g.y());
  auto heuristic = [&](int i, int j) { return (grid_.center(i, j) - goal_c).norm(); };

  std::vector<float> cost(states, std::numeric_limits<float>::infinity());
  std::vector<std::int32_t> parent(states, -1);
  std::vector<std::uint8_t> closed(states, 0);
  using Entry = std::pair<double, std::size_t>;  // (f, state)
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> open;
  cost[start_s] = 0;
  open.push({heuristic(s.x(), s.y()), start_s});
  const double res = grid_.resolution;
  bool found = false;
  while (!open.empty()) {
    const auto [f, state] = open.top();
    open.pop();
    if (closed[state]) continue;
    closed[state] = 1;
    ++out.expanded;
    if (state == goal_s) {
      found = true;
      break;
    }
    if (out.expanded >= options_.max_expansions) break;
    if (stop && out.expanded % options_.stop_check_interval == 0 && stop->stopRequested()) {
      out.reason = stopReason(*stop);
      return out;
    }
    const int k = static_cast<int>(state % kHeadings);
    const int i = static_cast<int>((state / kHeadings) % w), j = static_cast<int>(state / kHeadings / w);
    const double here = cost[state];
    auto relax = [&](int ni, int nj, int nk, double step_cost) {
      const std::size_t next = index(ni, nj, nk);
      if (closed[next] || here + step_cost >= cost[next]) return;
      cost[next] = static_cast<float>(here + step_cost);
      parent[next] = static_cast<std::int32_t>(state);
      open.push({cost[next] + heuristic(ni, nj), next});
    };
    // A step along the heading, onto a free cell.
    const int ni = i + steps_[k].di, nj = j + steps_[k].dj;
    if (grid_.inside(ni, nj) && grid_.at(ni, nj) == mapping::CellState::free && movesClear(blocked, i, j, forward_[k], kObstacle)) {
      const double length = res * std::hypot(steps_[k].di, steps_[k].dj);
      relax(ni, nj, k, length * (1.0 + proximity_.penalty(ni, nj)));
    }
    // A turn in place to either neighbouring heading.
    for (const int dir : {1, -1}) {
      const int nk = (k + dir + kHeadings) % kHeadings;
      if (!movesClear(blocked, i, j, dir > 0 ? left_[k] : right_[k], kOwn)) continue;
      relax(i, j, nk, options_.turn_cost_m_per_rad * std::abs(angleDiff(angles_[nk], angles_[k])));
    }
  }
  if (!found) return out.reason = PlanReason::goal_unreachable, out;

  std::vector<std::size_t> chain;
  for (std::int64_t at = static_cast<std::int64_t>(goal_s); at >= 0; at = parent[static_cast<std::size_t>(at)])
    chain.push_back(static_cast<std::size_t>(at));
  std::reverse(chain.begin(), chain.end());
  out.cost = cost[goal_s];
  // Waypoints: the start, each cell where the base turns between two straight steps, the goal.
  // A turn of more than half a turn in one place would be driven the other way round by
  // BaseController; the search never needs one (its cost), but say so if it happens.
  auto cellOfState = [&](std::size_t st) {
    return GridCell{static_cast<int>((st / kHeadings) % w), static_cast<int>(st / kHeadings / w)};
  };
  out.waypoints.push_back(start);
  double turned = 0;
  bool moved = false;
  for (std::size_t n = 1; n < chain.size(); ++n) {
    const GridCell a = cellOfState(chain[n - 1]), b = cellOfState(chain[n]);
    out.cells.push_back(a);
    if (a == b) {
      turned += angleDiff(angles_[chain[n] % kHeadings], angles_[chain[n - 1] % kHeadings]);
      continue;
    }
    if (moved && std::abs(turned) > 1e-9) {
      if (std::abs(turned) > M_PI + 1e-6) {
        BasePath none;
        none.reason = PlanReason::goal_unreachable;
        return none;
      }
      const Eigen::Vector2d c = grid_.center(a.i, a.j);
      out.waypoints.push_back({c.x(), c.y(), 0.0});
    }
    turned = 0;
    moved = true;
  }
  out.cells.push_back(cellOfState(chain.back()));
  out.waypoints.push_back(goal);
  out.smoothed = out.cells;
  for (std::size_t k = 0; k + 1 < out.waypoints.size(); ++k)
    out.waypoints[k].yaw = std::atan2(out.waypoints[k + 1].y - out.waypoints[k].y, out.waypoints[k + 1].x - out.waypoints[k].x);
  out.waypoints.back().yaw = goal.yaw;
  for (std::size_t k = 1; k < out.waypoints.size(); ++k) out.length_m += distance(out.waypoints[k - 1], out.waypoints[k]);
  return out;
}

std::optional<Eigen::Vector2d> LatticePlanner::sweepHits(const std::vector<Pose2D>& waypoints, double start_yaw,
                                                         double min_turn_rad) const {
  if (waypoints.empty()) return std::nullopt;
  const std::vector<std::uint8_t> blocked =
      blockedFor({waypoints.front().x, waypoints.front().y, start_yaw}, waypoints.back());
  auto hitAt = [&](const Eigen::Vector2d& p, double yaw, std::uint8_t blocking) -> std::optional<Eigen::Vector2d> {
    if (!poseMeets(blocked, p, yaw, blocking)) return std::nullopt;
    return p;
  };
  auto turn = [&](const Eigen::Vector2d& p, double from, double to) -> std::optional<Eigen::Vector2d> {
    const double by = angleDiff(to, from);
    if (std::abs(by) < min_turn_rad) return std::nullopt;
    const int m = std::max(1, static_cast<int>(std::ceil(std::abs(by) / kTurnSample)));
    for (int s = 0; s <= m; ++s)
      if (auto hit = hitAt(p, from + by * s / m, kOwn)) return hit;
    return std::nullopt;
  };
  double yaw = start_yaw;
  for (std::size_t k = 0; k + 1 < waypoints.size(); ++k) {
    const Eigen::Vector2d a(waypoints[k].x, waypoints[k].y), b(waypoints[k + 1].x, waypoints[k + 1].y);
    if ((b - a).norm() < 1e-6) continue;
    const double heading = std::atan2(b.y() - a.y(), b.x() - a.x());
    if (auto hit = turn(a, yaw, heading)) return hit;
    yaw = heading;
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / kDriveSample)));
    for (int s = 1; s <= n; ++s)
      if (auto hit = hitAt(a + (b - a) * (static_cast<double>(s) / n), heading, kObstacle)) return hit;
  }
  const Pose2D& last = waypoints.back();
  return turn({last.x, last.y}, yaw, last.yaw);
}

}  // namespace okrobot::planning
