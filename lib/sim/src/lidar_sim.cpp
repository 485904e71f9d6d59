// Simulation: procedural world, trajectory with loops, ray casting, GNSS synthesis.
#include <barymap/sim/lidar_sim.hpp>

#include <barymap/backend/se3.hpp>
#include <barymap/io/atomic_file.hpp>
#include <barymap/io/trajectory_io.hpp>

#include <GeographicLib/LocalCartesian.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <stdexcept>

namespace barymap::sim {

using namespace barymap::backend;

namespace {
constexpr double kPi = 3.14159265358979323846;

// A point along a rounded rectangle of the given size (corner radius r), arc length s.
Eigen::Vector3d roundedRectangle(double L, double W, double r, double s, double& heading) {
  const double a = L - 2 * r, b = W - 2 * r;
  const double quarter = 0.5 * kPi * r;
  const double perimeter = 2 * a + 2 * b + 4 * quarter;
  s = std::fmod(s, perimeter);
  if (s < 0) s += perimeter;
  const double seg[8] = {a, quarter, b, quarter, a, quarter, b, quarter};
  // Start at the middle-left of the bottom straight, driving +x.
  Eigen::Vector2d p(-a / 2, -W / 2);
  heading = 0.0;
  for (int k = 0; k < 8; ++k) {
    const double d = std::min(s, seg[k]);
    if (k % 2 == 0) {
      p += d * Eigen::Vector2d(std::cos(heading), std::sin(heading));
    } else {
      const Eigen::Vector2d c = p + r * Eigen::Vector2d(-std::sin(heading), std::cos(heading));
      const double phi = d / r;
      const Eigen::Vector2d rel = p - c;
      p = c + Eigen::Rotation2Dd(phi) * rel;
      heading += phi;
    }
    s -= d;
    if (s <= 0) break;
  }
  return Eigen::Vector3d(p.x(), p.y(), 0.0);
}
}  // namespace

ProceduralWorld::ProceduralWorld(const LidarSimOptions& o) {
  if (o.route == SimRoute::Drive)
    buildDriveRoads(o);
  else
    buildTownBlock(o);
}

ProceduralWorld ProceduralWorld::near(const Eigen::Vector3d& c, double radius) const {
  ProceduralWorld w;
  for (const Box& b : boxes_)
    if ((c - c.cwiseMax(b.lo).cwiseMin(b.hi)).norm() <= radius) w.boxes_.push_back(b);
  for (const Pole& p : poles_)
    if ((c.head<2>() - p.center).norm() - p.radius <= radius) w.poles_.push_back(p);
  return w;
}

void ProceduralWorld::buildTownBlock(const LidarSimOptions& o) {
  std::mt19937 rng(o.seed * 7919u + 1u);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double L = o.block_length, W = o.block_width;
  // Ground: a thin, very large box (so one primitive type does it all).
  boxes_.push_back({Eigen::Vector3d(-1e4, -1e4, -1.0), Eigen::Vector3d(1e4, 1e4, 0.0), 0.25f});
  // The central block: a row of buildings inside the loop, at least 4 m from the road.
  for (double x = -L / 2 + 4; x < L / 2 - 6; x += 5.0 + 3 * u(rng)) {
    const double w = std::min(3.0 + 2 * u(rng), L / 2 - 4 - x);
    boxes_.push_back({Eigen::Vector3d(x, -W / 2 + 4, 0), Eigen::Vector3d(x + w, W / 2 - 4, 5 + 12 * u(rng)), 0.6f});
  }
  // Outer buildings along all four sides, 9-12 m outside the road.
  for (double x = -L / 2 - 10; x < L / 2 + 10; x += 10.0 + 6 * u(rng)) {
    const double w = 5 + 5 * u(rng), off = 9 + 3 * u(rng);
    boxes_.push_back(
        {Eigen::Vector3d(x, -W / 2 - off - 8, 0), Eigen::Vector3d(x + w, -W / 2 - off, 5 + 15 * u(rng)), 0.55f});
    boxes_.push_back(
        {Eigen::Vector3d(x, W / 2 + off, 0), Eigen::Vector3d(x + w, W / 2 + off + 8, 5 + 15 * u(rng)), 0.55f});
  }
  for (double y = -W / 2; y < W / 2; y += 10.0 + 6 * u(rng)) {
    const double w = 5 + 5 * u(rng), off = 9 + 3 * u(rng);
    boxes_.push_back(
        {Eigen::Vector3d(-L / 2 - off - 8, y, 0), Eigen::Vector3d(-L / 2 - off, y + w, 5 + 15 * u(rng)), 0.55f});
    boxes_.push_back(
        {Eigen::Vector3d(L / 2 + off, y, 0), Eigen::Vector3d(L / 2 + off + 8, y + w, 5 + 15 * u(rng)), 0.55f});
  }
  // Parked cars and boxes beside the road, poles along it, small clutter.
  auto besideRoad = [&](double min_off, double max_off) {
    const double s = u(rng) * 2 * (L + W);
    double heading = 0;
    const Eigen::Vector3d p = roundedRectangle(L, W, 5.0, s, heading);
    const double side = u(rng) < 0.5 ? -1.0 : 1.0, off = min_off + (max_off - min_off) * u(rng);
    return Eigen::Vector2d(p.x() - side * off * std::sin(heading), p.y() + side * off * std::cos(heading));
  };
  for (int k = 0; k < o.boxes; ++k) {
    const Eigen::Vector2d c = besideRoad(3.0, 3.8);
    const double a = 1 + 1.5 * u(rng), b = 1 + 1.5 * u(rng), h = 1 + 1.5 * u(rng);
    boxes_.push_back(
        {Eigen::Vector3d(c.x() - a / 2, c.y() - b / 2, 0), Eigen::Vector3d(c.x() + a / 2, c.y() + b / 2, h), 0.8f});
  }
  for (int k = 0; k < o.poles; ++k) poles_.push_back({besideRoad(2.5, 3.8), 0.1 + 0.15 * u(rng), 3 + 5 * u(rng), 0.9f});
  for (int k = 0; k < o.clutter; ++k) {
    const Eigen::Vector2d c = besideRoad(2.5, 3.8);
    const double a = 0.2 + 0.5 * u(rng), h = 0.2 + 0.8 * u(rng);
    boxes_.push_back({Eigen::Vector3d(c.x() - a, c.y() - a, 0), Eigen::Vector3d(c.x() + a, c.y() + a, h), 0.4f});
  }
}

namespace {
constexpr double kDriveCorner = 20.0;  // corner radius of the drive circuit, metres

double roundedPerimeter(double L, double W, double r) { return 2 * (L - 2 * r) + 2 * (W - 2 * r) + 2 * kPi * r; }

// A point `offset` metres left of the route at arc length s (negative: right, the outside).
Eigen::Vector2d besideRoute(double L, double W, double r, double s, double offset, double& heading) {
  const Eigen::Vector3d p = roundedRectangle(L, W, r, s, heading);
  return Eigen::Vector2d(p.x() - offset * std::sin(heading), p.y() + offset * std::cos(heading));
}
}  // namespace

void ProceduralWorld::buildDriveRoads(const LidarSimOptions& o) {
  std::mt19937 rng(o.seed * 7919u + 3u);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double L = o.drive_length, W = o.drive_width, r = kDriveCorner, P = roundedPerimeter(L, W, r);
  boxes_.push_back({Eigen::Vector3d(-1e4, -1e4, -1.0), Eigen::Vector3d(1e4, 1e4, 0.0), 0.25f});
  double h = 0.0;
  // Street lights and signs every 20-60 m, either side.
  for (double s = 10 * u(rng); s < P; s += 20 + 40 * u(rng)) {
    const double side = u(rng) < 0.5 ? -1.0 : 1.0;
    poles_.push_back({besideRoute(L, W, r, s, side * (4 + 2 * u(rng)), h), 0.1 + 0.1 * u(rng), 4 + 4 * u(rng), 0.9f});
  }
  // Guard rails on the outside in stretches of 40-160 m, as 4 m pieces (axis-aligned boxes follow
  // the straights; in the corners they become short posts).
  for (double s = 50 * u(rng); s < P;) {
    const double length = 40 + 120 * u(rng);
    for (double t = s; t < std::min(P, s + length); t += 4.0) {
      const Eigen::Vector2d c = besideRoute(L, W, r, t, -4.5, h);
      const double along_x = std::abs(std::cos(h)) > 0.9 ? 2.0 : (std::abs(std::sin(h)) > 0.9 ? 0.05 : 0.3);
      const double along_y = std::abs(std::sin(h)) > 0.9 ? 2.0 : (std::abs(std::cos(h)) > 0.9 ? 0.05 : 0.3);
      boxes_.push_back({Eigen::Vector3d(c.x() - along_x, c.y() - along_y, 0.3),
                        Eigen::Vector3d(c.x() + along_x, c.y() + along_y, 0.8), 0.7f});
    }
    s += length + 30 + 170 * u(rng);
  }
  // Trees: a trunk and a crown of small boxes (vegetation-like clutter), every 30-100 m.
  for (double s = 30 * u(rng); s < P; s += 30 + 70 * u(rng)) {
    const double side = u(rng) < 0.5 ? -1.0 : 1.0;
    const Eigen::Vector2d c = besideRoute(L, W, r, s, side * (6 + 6 * u(rng)), h);
    poles_.push_back({c, 0.15 + 0.15 * u(rng), 2.5 + u(rng), 0.5f});
    const int leaves = 6 + static_cast<int>(7 * u(rng));
    for (int k = 0; k < leaves; ++k) {
      const Eigen::Vector3d m(c.x() + 4 * (u(rng) - 0.5), c.y() + 4 * (u(rng) - 0.5), 2.5 + 3 * u(rng));
      const double a = 0.3 + 0.6 * u(rng);
      boxes_.push_back({m - Eigen::Vector3d(a, a, a), m + Eigen::Vector3d(a, a, a), 0.35f});
    }
  }
  // Roadside clutter (bushes every 4-16 m on average, fence posts in stretches), at the density
  // `roadside`: what real roads have between their poles; 0 leaves the road bare.
  if (o.roadside > 0) {
    for (double s = 0; s < P; s += (4 + 12 * u(rng)) / o.roadside) {
      const double side = u(rng) < 0.5 ? -1.0 : 1.0;
      const Eigen::Vector2d c = besideRoute(L, W, r, s, side * (5 + 7 * u(rng)), h);
      const int parts = 2 + static_cast<int>(4 * u(rng));
      for (int k = 0; k < parts; ++k) {
        const Eigen::Vector3d m(c.x() + 1.5 * (u(rng) - 0.5), c.y() + 1.5 * (u(rng) - 0.5), 0.2 + 1.0 * u(rng));
        const double a = 0.2 + 0.5 * u(rng);
        boxes_.push_back({Eigen::Vector3d(m.x() - a, m.y() - a, 0.0), m + Eigen::Vector3d(a, a, a), 0.3f});
      }
    }
    for (double s = 100 * u(rng); s < P;) {
      const double length = 50 + 100 * u(rng), side = u(rng) < 0.5 ? -1.0 : 1.0;
      for (double t = s; t < std::min(P, s + length); t += 3.0)
        poles_.push_back({besideRoute(L, W, r, t, side * 7.0, h), 0.06, 1.2, 0.6f});
      s += length + (100 + 200 * u(rng)) / o.roadside;
    }
  }
  // Buildings only near the corners (hamlets); the straights between are open road.
  double corner_start = 0.0;
  for (int side = 0; side < 4; ++side) {
    corner_start += side % 2 == 0 ? L - 2 * r : W - 2 * r;
    const double c0 = corner_start - 60, c1 = corner_start + 0.5 * kPi * r + 60;
    for (double s = c0; s < c1; s += 12 + 10 * u(rng)) {
      const double off = -(14 + 8 * u(rng));
      const Eigen::Vector2d c = besideRoute(L, W, r, s, off, h);
      const double a = 3 + 4 * u(rng), b = 3 + 4 * u(rng);
      boxes_.push_back(
          {Eigen::Vector3d(c.x() - a, c.y() - b, 0), Eigen::Vector3d(c.x() + a, c.y() + b, 4 + 11 * u(rng)), 0.55f});
    }
    corner_start += 0.5 * kPi * r;
  }
}

bool ProceduralWorld::cast(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double max_range, double& best,
                           float& intensity) const {
  best = max_range;
  bool hit = false;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  float refl = 0;
  for (const Box& b : boxes_) {
    double t0 = 1e-6, t1 = best;
    int axis = -1;
    double sign = 0;
    bool miss = false;
    for (int a = 0; a < 3 && !miss; ++a) {
      if (std::abs(d[a]) < 1e-12) {
        if (o[a] < b.lo[a] || o[a] > b.hi[a]) miss = true;
        continue;
      }
      double ta = (b.lo[a] - o[a]) / d[a], tb = (b.hi[a] - o[a]) / d[a];
      double s = -1.0;
      if (ta > tb) std::swap(ta, tb), s = 1.0;
      if (ta > t0) t0 = ta, axis = a, sign = s;
      if (tb < t1) t1 = tb;
      if (t0 > t1) miss = true;
    }
    if (miss || axis < 0 || t0 >= best) continue;
    best = t0;
    hit = true;
    normal = Eigen::Vector3d::Zero();
    normal[axis] = sign;
    refl = b.reflectivity;
  }
  for (const Pole& p : poles_) {
    const Eigen::Vector2d oc(o.x() - p.center.x(), o.y() - p.center.y());
    const Eigen::Vector2d dd(d.x(), d.y());
    const double A = dd.squaredNorm();
    if (A < 1e-12) continue;
    const double B = 2 * oc.dot(dd), C = oc.squaredNorm() - p.radius * p.radius;
    const double disc = B * B - 4 * A * C;
    if (disc < 0) continue;
    const double t = (-B - std::sqrt(disc)) / (2 * A);
    if (t <= 1e-6 || t >= best) continue;
    const double z = o.z() + t * d.z();
    if (z < 0 || z > p.height) continue;
    best = t;
    hit = true;
    const Eigen::Vector2d n2 = (oc + t * dd).normalized();
    normal = Eigen::Vector3d(n2.x(), n2.y(), 0);
    refl = p.reflectivity;
  }
  if (hit) intensity = static_cast<float>(100.0 * refl * std::abs(normal.dot(d)));
  return hit;
}

double ProceduralWorld::distanceToSurface(const Eigen::Vector3d& p) const {
  double best = std::numeric_limits<double>::infinity();
  for (const Box& b : boxes_) {
    // Distance to the box's surface (inside: to the nearest face).
    const Eigen::Vector3d q = p.cwiseMax(b.lo).cwiseMin(b.hi);
    double d = (p - q).norm();
    if (d == 0.0) {
      d = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) d = std::min({d, p[a] - b.lo[a], b.hi[a] - p[a]});
    }
    best = std::min(best, d);
  }
  for (const Pole& pl : poles_) {
    const double radial = std::abs((p.head<2>() - pl.center).norm() - pl.radius);
    const double above = std::max(0.0, p.z() - pl.height);
    best = std::min(best, std::hypot(radial, above));
  }
  return best;
}

namespace {
// The drive: a speed profile along the circuit (cruise, 0.5x in the corners, 1.5 m/s^2 up and
// 2.5 m/s^2 down, from rest or options.start_speed, one stop), then scans by distance or by time.
SimulatedRoute driveRoute(const LidarSimOptions& o) {
  const double L = o.drive_length, W = o.drive_width, r = kDriveCorner, P = roundedPerimeter(L, W, r);
  std::mt19937 rng(o.seed * 31u + 7u);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  // Scan positions along the route (by distance), or the route length (by time).
  std::vector<double> at_s;
  const double stop_s = P / 3;
  if (o.scan_spacing > 0) {
    double s = 0.0;
    for (int k = 0; k < o.scans; ++k) {
      at_s.push_back(s);
      const double next = s + o.scan_spacing * (0.7 + 0.6 * u(rng));
      if (o.stop_seconds > 0 && s < stop_s && next >= stop_s && static_cast<int>(at_s.size()) + 1 < o.scans) {
        at_s.push_back(stop_s);  // the moment the vehicle stops, and 1 m after it moves on
        s = stop_s + 1.0;
        ++k;
      } else {
        s = next;
      }
    }
  }
  const double total = (at_s.empty() ? o.laps * P : at_s.back()) + 1.0;
  const double ds = 0.25;
  const int n = static_cast<int>(std::ceil(total / ds)) + 1;
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) {
    const double s = i * ds;
    // The corners are where the heading turns: compare the heading 30 m ahead and behind.
    double h0 = 0.0, h1 = 0.0;
    roundedRectangle(L, W, r, s - 30, h0);
    roundedRectangle(L, W, r, s + 30, h1);
    const double turn = std::abs(std::remainder(h1 - h0, 2 * kPi));
    v[i] = o.speed * (turn > 0.1 ? 0.5 : 1.0);
    if (o.stop_seconds > 0 && std::abs(s - stop_s) < ds / 2) v[i] = 0.0;
  }
  v[0] = std::min(v[0], o.start_speed);
  for (int i = n - 2; i >= 0; --i) v[i] = std::min(v[i], std::sqrt(v[i + 1] * v[i + 1] + 2 * 2.5 * ds));
  for (int i = 1; i < n; ++i) v[i] = std::min(v[i], std::sqrt(v[i - 1] * v[i - 1] + 2 * 1.5 * ds));
  std::vector<double> t(n, 0.0);  // time of arrival at s = i * ds, the stop included
  for (int i = 1; i < n; ++i) {
    t[i] = t[i - 1] + ds / std::max(0.5 * (v[i] + v[i - 1]), 1e-3);
    if (o.stop_seconds > 0 && std::abs((i - 1) * ds - stop_s) < ds / 2) t[i] += o.stop_seconds;
  }
  const auto time_at = [&](double s) {
    const double x = std::clamp(s / ds, 0.0, n - 1.0);
    const int i = std::min(static_cast<int>(x), n - 2);
    return t[i] + (x - i) * (t[i + 1] - t[i]);
  };
  const auto s_at = [&](double time) {
    const size_t i = static_cast<size_t>(std::upper_bound(t.begin(), t.end(), time) - t.begin());
    if (i == 0) return 0.0;
    if (i >= t.size()) return (n - 1) * ds;
    return ds * (i - 1 + (time - t[i - 1]) / (t[i] - t[i - 1]));
  };
  if (at_s.empty())
    for (int k = 0; k < o.scans; ++k) at_s.push_back(s_at(k / o.scan_rate_hz));
  SimulatedRoute route;
  const auto poseAt = [&](double s) {
    double heading = 0.0;
    Eigen::Vector3d p = roundedRectangle(L, W, r, s, heading);
    const double lateral = 0.3 * std::sin(2 * kPi * s / 80.0);  // lane keeping
    p.x() -= lateral * std::sin(heading);
    p.y() += lateral * std::cos(heading);
    p.z() = o.sensor_height + 1.5 * std::sin(2 * kPi * s / P);  // a gentle hill
    const double pitch = -std::atan(1.5 * 2 * kPi / P * std::cos(2 * kPi * s / P));
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(heading + 0.02 * std::cos(2 * kPi * s / 80.0), Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(pitch + 0.01 * std::sin(s / 9.0), Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(0.01 * std::cos(s / 6.0), Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
    T.translation() = p;
    return T;
  };
  for (double s : at_s) {
    route.T_world_sensor.push_back(poseAt(s));
    route.times.push_back(1700000000.0 + time_at(s));
    if (o.sweep_seconds > 0) route.T_world_sensor_end.push_back(poseAt(s_at(time_at(s) + o.sweep_seconds)));
  }
  return route;
}
}  // namespace

SimulatedRoute simulatedRoute(const LidarSimOptions& o) {
  if (o.route == SimRoute::Drive) return driveRoute(o);
  SimulatedRoute route;
  route.T_world_sensor = simulatedTrajectory(o);
  for (int k = 0; k < o.scans; ++k) route.times.push_back(1700000000.0 + 3600.0 * o.drive + k / o.scan_rate_hz);
  return route;
}

std::vector<Eigen::Isometry3d> simulatedTrajectory(const LidarSimOptions& o) {
  if (o.route == SimRoute::Drive) return driveRoute(o).T_world_sensor;
  const double r = 5.0;
  const double a = o.block_length - 2 * r, b = o.block_width - 2 * r;
  const double quarter = 0.5 * kPi * r;
  const double perimeter = 2 * a + 2 * b + 4 * quarter;
  const double total = perimeter * o.laps;
  // Another drive of the same block starts elsewhere on it, every other one the other way round.
  const double start = std::fmod(0.37 * o.drive, 1.0) * perimeter, direction = o.drive % 2 ? -1.0 : 1.0;
  const auto place = [&](double s) { return start + direction * s; };
  // Scans are evenly spaced in time; the vehicle slows down smoothly for the corners, as a real one
  // would.
  // Speed factor: 0.6 in the corners, ramping linearly to 1 over 5 m before and after them.
  auto speed = [&](double s) {
    s = std::fmod(place(s), perimeter);
    if (s < 0) s += perimeter;
    const double seg[8] = {a, quarter, b, quarter, a, quarter, b, quarter};
    double start = 0.0, nearest = 1e9;
    for (int k = 0; k < 8; ++k) {
      if (k % 2 == 1) {
        const double lo = start, hi = start + seg[k];
        const double d = s < lo ? lo - s : (s > hi ? s - hi : 0.0);
        nearest = std::min({nearest, d, std::abs(s - perimeter - lo), std::abs(s + perimeter - hi)});
      }
      start += seg[k];
    }
    return 0.6 + 0.4 * std::clamp(nearest / 5.0, 0.0, 1.0);
  };
  const int table = 20000;
  std::vector<double> time_at(table + 1, 0.0);  // time (arbitrary unit) to reach s = total * i / table
  for (int i = 0; i < table; ++i) {
    const double s = total * (i + 0.5) / table;
    time_at[i + 1] = time_at[i] + (total / table) / speed(s);
  }
  std::vector<Eigen::Isometry3d> poses(o.scans);
  for (int k = 0; k < o.scans; ++k) {
    const double t = time_at[table] * k / std::max(1, o.scans);
    const size_t i = static_cast<size_t>(std::upper_bound(time_at.begin(), time_at.end(), t) - time_at.begin()) - 1;
    const double frac = i < static_cast<size_t>(table) ? (t - time_at[i]) / (time_at[i + 1] - time_at[i]) : 0.0;
    const double s = total * (static_cast<double>(i) + frac) / table;
    double heading = 0.0;
    Eigen::Vector3d p = roundedRectangle(o.block_length, o.block_width, r, place(s), heading);
    if (direction < 0) heading += kPi;
    // A lateral weave, different on each lap, and gentle roll/pitch from the road.
    const double lap = std::floor(s / perimeter);
    const double lateral = 0.6 * std::sin(2 * kPi * s / 23.0 + lap);
    p.x() -= lateral * std::sin(heading);
    p.y() += lateral * std::cos(heading);
    p.z() = o.sensor_height + 0.3 * std::sin(2 * kPi * s / perimeter);
    const double yaw = heading + 0.05 * std::cos(2 * kPi * s / 23.0 + lap);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(0.02 * std::sin(s / 7.0), Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(0.015 * std::cos(s / 5.0), Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
    T.translation() = p;
    poses[k] = T;
  }
  return poses;
}

std::vector<io::PointXYZI> simulateScan(const ProceduralWorld& full_world, const Eigen::Isometry3d& T_world_sensor,
                                        const LidarSimOptions& o, std::uint32_t seed,
                                        const Eigen::Isometry3d* T_world_sensor_end, std::vector<double>* time) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const int azimuths = static_cast<int>(std::round(360.0 / o.azimuth_resolution_deg));
  std::vector<io::PointXYZI> points;
  points.reserve(static_cast<size_t>(azimuths) * o.beams);
  if (time) time->clear();
  const double moved =
      T_world_sensor_end ? (T_world_sensor_end->translation() - T_world_sensor.translation()).norm() : 0.0;
  const ProceduralWorld world = full_world.near(T_world_sensor.translation(), o.max_range + moved);
  // Per azimuth column: the sensor's pose at that instant of the sweep.
  std::vector<Eigen::Isometry3d> column_pose(static_cast<size_t>(azimuths), T_world_sensor);
  if (T_world_sensor_end)
    for (int k = 0; k < azimuths; ++k)
      column_pose[static_cast<size_t>(k)] = interpolatePose(T_world_sensor, *T_world_sensor_end, double(k) / azimuths);
  const double blocked = o.blocked_sector_deg * kPi / 180.0;
  for (int b = 0; b < o.beams; ++b) {
    const double elev =
        (o.vertical_fov_min_deg + (o.vertical_fov_max_deg - o.vertical_fov_min_deg) * b / std::max(1, o.beams - 1)) *
        kPi / 180.0;
    for (int k = 0; k < azimuths; ++k) {
      const double az = 2 * kPi * k / azimuths;
      if (blocked > 0 && std::abs(az - kPi) < blocked / 2) continue;
      const Eigen::Vector3d d_sensor(std::cos(elev) * std::cos(az), std::cos(elev) * std::sin(az), std::sin(elev));
      double s;
      float intensity;
      const Eigen::Isometry3d& T = column_pose[static_cast<size_t>(k)];
      if (!world.cast(T.translation(), T.linear() * d_sensor, o.max_range, s, intensity)) continue;
      const double sigma = o.range_noise + o.range_noise_per_m * s;
      const double range = s + noise(rng, std::normal_distribution<double>::param_type(0.0, sigma));
      if (o.dropout > 0 && u(rng) < o.dropout) continue;
      if (range < 0.5) continue;
      const Eigen::Vector3f p = (range * d_sensor).cast<float>();
      points.push_back({p.x(), p.y(), p.z(), intensity});
      if (time) time->push_back(o.sweep_seconds * k / azimuths);
    }
  }
  return points;
}

LidarSimSequence simulateLidarSequence(const std::string& out_dir, const LidarSimOptions& o,
                                       const std::function<void(int, int)>& progress) {
  if (o.scans < 2) throw std::invalid_argument("simulate: at least 2 scans are needed");
  if (o.beams < 1 || o.azimuth_resolution_deg <= 0 || o.max_range <= 0)
    throw std::invalid_argument("simulate: beams, azimuth resolution and max range must be positive");
  namespace fs = std::filesystem;
  fs::create_directories(fs::path(out_dir) / "scans");
  const ProceduralWorld world(o);
  const SimulatedRoute route = simulatedRoute(o);
  const std::vector<Eigen::Isometry3d>& T_world = route.T_world_sensor;
  LidarSimSequence seq;
  // World = the first scan's frame (as barymap map reports its poses).
  const Eigen::Isometry3d T_first_inv = T_world.front().inverse();
  for (int k = 0; k < o.scans; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d.pcd", k);
    const bool swept = !route.T_world_sensor_end.empty();
    std::vector<double> time;
    const std::vector<io::PointXYZI> points =
        simulateScan(world, T_world[k], o, (o.seed + 7919u * o.drive) * 100003u + static_cast<std::uint32_t>(k),
                     swept ? &route.T_world_sensor_end[k] : nullptr, swept ? &time : nullptr);
    io::writePcdBinary((fs::path(out_dir) / "scans" / name).string(), points, swept ? &time : nullptr);
    seq.T_world_scan.push_back(T_first_inv * T_world[k]);
    seq.times.push_back(route.times[k]);
    if (k > 0) seq.path_length += (T_world[k].translation() - T_world[k - 1].translation()).norm();
    if (progress) progress(k + 1, o.scans);
  }
  io::writeTrajectoryKitti((fs::path(out_dir) / "ground_truth_kitti.txt").string(), seq.T_world_scan);
  io::writeFileAtomically((fs::path(out_dir) / "times.txt").string(), [&](std::ostream& os) {
    char buf[32];
    for (double t : seq.times) {
      std::snprintf(buf, sizeof buf, "%.6f\n", t);
      os << buf;
    }
  });
  // GNSS: the simulator's own world frame (not the first scan's) is ENU at the origin.
  GeographicLib::LocalCartesian enu(o.origin_lat, o.origin_lon, o.origin_alt);
  std::mt19937 rng(o.seed + 99u + 1013u * o.drive);
  std::normal_distribution<double> n(0.0, 1.0);
  io::writeFileAtomically((fs::path(out_dir) / "gnss.csv").string(), [&](std::ostream& os) {
    os << "time,lat,lon,alt,sigma_h,sigma_v\n";
    char buf[160];
    for (int k = 0; k < o.scans; k += std::max(1, o.gnss_every)) {
      const Eigen::Vector3d p = T_world[k].translation();
      double lat, lon, alt;
      enu.Reverse(p.x() + o.gnss_sigma_h * n(rng), p.y() + o.gnss_sigma_h * n(rng), p.z() + o.gnss_sigma_v * n(rng),
                  lat, lon, alt);
      std::snprintf(buf, sizeof buf, "%.6f,%.9f,%.9f,%.3f,%.3f,%.3f\n", seq.times[k], lat, lon, alt, o.gnss_sigma_h,
                    o.gnss_sigma_v);
      os << buf;
    }
  });
  return seq;
}

}  // namespace barymap::sim
