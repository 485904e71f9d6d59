// Front end: the parts the mapping pipeline is made of, each against independent truth:
// odometry and loop closure on simulated scans (the simulator's poses), GNSS matching against a
// brute-force search, per-scan poses and edge information against their definitions.
#include <barymap/frontend/gnss_matching.hpp>
#include <barymap/frontend/keyframe_clouds.hpp>
#include <barymap/frontend/keyframe_graph.hpp>
#include <barymap/frontend/loop_closure.hpp>
#include <barymap/frontend/odometry.hpp>
#include <barymap/frontend/preprocess.hpp>

#include <barymap/backend/se3.hpp>
#include <barymap/sim/lidar_sim.hpp>

#include "../support/simulated_scan.hpp"
#include "spill_file.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

namespace barymap::frontend {

using namespace barymap::backend;
namespace {

using test::simulatedScan;

double translationError(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.inverse() * b).translation().norm();
}

using Scene = test::SimulatedDrive;

const Scene& scene() {
  static const Scene s;
  return s;
}

// Every tracked scan becomes a keyframe of the next scans' submap.
void addKeyframe(std::vector<Keyframe>& keyframes, Odometry& odometry, int i, const OdometryStep& step,
                 const RegistrationCloud& scan) {
  keyframes.push_back({i, step.T_world_scan, scan, odometry.travelled()});
  odometry.submapChanged();
}

// Odometry tracks a stretch of the simulated drive (every scan a keyframe) to centimetres of the
// simulator's poses, with no scan degraded, and its path length is the true one.
TEST(Odometry, TracksASimulatedDriveToTheTruth) {
  const Scene& s = scene();
  const MappingConfig c;
  Odometry odometry(c.registration, c.motion, c.variance);
  std::vector<Keyframe> keyframes;
  double true_length = 0.0;
  for (int i = 0; i < 12; ++i) {
    const RegistrationCloud scan = s.scan(i);
    const OdometryStep step = odometry.track(scan, 0.1 * i, keyframes);
    EXPECT_FALSE(step.degraded) << "scan " << i;
    EXPECT_LT(translationError(step.T_world_scan, s.truth[i]), 0.05) << "scan " << i;
    EXPECT_LT(logSO3((step.T_world_scan.inverse() * s.truth[i]).linear()).norm(), 0.5 * M_PI / 180) << "scan " << i;
    if (i > 0) true_length += (s.truth[i].translation() - s.truth[i - 1].translation()).norm();
    addKeyframe(keyframes, odometry, i, step, scan);
  }
  EXPECT_NEAR(odometry.travelled(), true_length, 0.02 * true_length);
}

// A denser sample at the fine distance (registration.refine_source_points) brings the steps
// nearer the simulator's than the 700 points that chose the start.
TEST(Odometry, ADenserFineStageRefinesTheSteps) {
  const Scene& s = scene();
  const auto stepError = [&](int refine_points) {
    MappingConfig c;
    c.registration.refine_source_points = refine_points;
    Odometry odometry(c.registration, c.motion, c.variance);
    std::vector<Keyframe> keyframes;
    double sum = 0.0;
    Eigen::Isometry3d previous = Eigen::Isometry3d::Identity();
    for (int i = 0; i < 12; ++i) {
      const RegistrationCloud scan = s.scan(i);
      const OdometryStep step = odometry.track(scan, 0.1 * i, keyframes);
      EXPECT_FALSE(step.degraded) << "scan " << i;
      if (i > 0) sum += translationError(s.truth[i - 1].inverse() * s.truth[i], previous.inverse() * step.T_world_scan);
      previous = step.T_world_scan;
      addKeyframe(keyframes, odometry, i, step, scan);
    }
    return sum / 11;
  };
  const double sparse = stepError(0), dense = stepError(5000);
  std::printf("mean step error: %.4f m sparse, %.4f m refined\n", sparse, dense);
  EXPECT_LT(dense, 0.8 * sparse);
}

// The motion model is a twist per second: a skipped scan (twice the gap) is predicted and
// registered as well as the others.
TEST(Odometry, AGapIsPredictedByTheVelocityPerSecond) {
  const Scene& s = scene();
  const MappingConfig c;
  Odometry odometry(c.registration, c.motion, c.variance);
  std::vector<Keyframe> keyframes;
  for (int i : {0, 1, 2, 3, 5, 7, 8}) {  // scans 4 and 6 lost
    const RegistrationCloud scan = s.scan(i);
    const OdometryStep step = odometry.track(scan, 0.1 * i, keyframes);
    EXPECT_FALSE(step.degraded) << "scan " << i;
    EXPECT_LT(translationError(step.T_world_scan, s.truth[i]), 0.05) << "scan " << i;
    addKeyframe(keyframes, odometry, i, step, scan);
  }
}

// A long gap (a stop, a dropout) does not turn the last velocity into a long step: beyond
// motion.prior_horizon the prior widens, zero motion is among the starts, and the scan decides.
// The old model extrapolated 21 s of a 9.5 m/s velocity (200 m) and took what it found there.
TEST(Odometry, ALongGapDoesNotExtrapolateTheVelocity) {
  const Scene& s = scene();
  const MappingConfig c;
  Odometry odometry(c.registration, c.motion, c.variance);
  std::vector<Keyframe> keyframes;
  const double times[] = {0.0, 0.1, 0.2, 21.2};  // the vehicle moved one step in 21 s
  for (int i = 0; i < 4; ++i) {
    const RegistrationCloud scan = s.scan(i);
    const OdometryStep step = odometry.track(scan, times[i], keyframes);
    EXPECT_FALSE(step.degraded) << "scan " << i;
    EXPECT_LT(translationError(step.T_world_scan, s.truth[i]), 0.05) << "scan " << i;
    addKeyframe(keyframes, odometry, i, step, scan);
  }
}

// A recording cut from a drive at speed: no velocity yet, and a first step of 3 wide stages,
// beyond the old search (starts out to two wide stages, which took a short alias): it is found
// as far as the scan sees (its median range), and the steps after it follow the truth.
TEST(Odometry, AFirstStepBeyondTwoWideStagesIsFound) {
  sim::LidarSimOptions o;
  o.route = sim::SimRoute::Drive;
  o.beams = 16;
  o.azimuth_resolution_deg = 0.8;
  o.scans = 60;
  o.start_speed = 15.0;
  const sim::ProceduralWorld world(o);
  const std::vector<Eigen::Isometry3d> trajectory = sim::simulatedTrajectory(o);
  const MappingConfig c;
  int first = 1;
  while (translationError(trajectory[0], trajectory[first]) < 3.0 * c.registration.max_correspondence_wide) ++first;
  Odometry odometry(c.registration, c.motion, c.variance);
  std::vector<Keyframe> keyframes;
  for (int i : {0, first, first + 1, first + 2, first + 3}) {
    const RegistrationCloud scan = simulatedScan(world, o, trajectory[i], 100 + i);
    const OdometryStep step = odometry.track(scan, 0.1 * i, keyframes);
    EXPECT_FALSE(step.degraded) << "scan " << i;
    EXPECT_LT(translationError(step.T_world_scan, trajectory[0].inverse() * trajectory[i]), 0.05) << "scan " << i;
    addKeyframe(keyframes, odometry, i, step, scan);
  }
}

// A scan no start registers (here: points of nowhere) is degraded and tracking goes on: the
// next scans are predicted from the last registered one over the whole gap and register to the
// truth.
TEST(Odometry, AScanNoStartRegistersDoesNotEndTracking) {
  const Scene& s = scene();
  const MappingConfig c;
  Odometry odometry(c.registration, c.motion, c.variance);
  std::vector<Keyframe> keyframes;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-30.0f, 30.0f);
  RegistrationCloud nowhere;
  for (int k = 0; k < 2000; ++k) {
    PointT p;
    p.x = u(rng), p.y = u(rng), p.z = 0.1f * u(rng), p.intensity = 0.0f;
    nowhere.points->push_back(p);
  }
  nowhere = prepareCloud(nowhere.points, c.registration.covariance_neighbors);
  for (int i = 0; i < 10; ++i) {
    const bool lost = i == 4 || i == 5;
    const RegistrationCloud scan = lost ? nowhere : s.scan(i);
    const OdometryStep step = odometry.track(scan, 0.1 * i, keyframes);
    EXPECT_EQ(step.degraded, lost) << "scan " << i;
    if (lost) continue;
    EXPECT_LT(translationError(step.T_world_scan, s.truth[i]), 0.05) << "scan " << i;
    addKeyframe(keyframes, odometry, i, step, scan);
  }
}

// The overlap a result needs follows the recent matches: min_inlier_share of the median inlier
// ratio of the registered scans (the last 20), never below min_inlier_ratio.
TEST(Odometry, TheOverlapNeededFollowsTheRecentMatches) {
  const Scene& s = scene();
  const MappingConfig c;
  Odometry odometry(c.registration, c.motion, c.variance);
  EXPECT_EQ(odometry.minInlierRatio(), c.registration.min_inlier_ratio);
  std::vector<Keyframe> keyframes;
  std::vector<double> ratios;
  for (int i = 0; i < 8; ++i) {
    const RegistrationCloud scan = s.scan(i);
    const OdometryStep step = odometry.track(scan, 0.1 * i, keyframes);
    if (i > 0) ratios.push_back(step.inlier_ratio);
    addKeyframe(keyframes, odometry, i, step, scan);
  }
  std::sort(ratios.begin(), ratios.end());
  const double median = ratios[ratios.size() / 2];
  ASSERT_GT(median, 0.5);
  EXPECT_DOUBLE_EQ(odometry.minInlierRatio(),
                   std::max(c.registration.min_inlier_ratio, c.registration.min_inlier_share * median));
}

// A step whose speed jumps and jumps back at once is marked: scan 7 stamped 0.06 s early makes
// step 6-7 2.5x as fast as the others and 7-8 0.6x. Both are degenerate (speed_jump), the pose
// is still the registered one, and no other step is marked.
TEST(Odometry, ASpeedThatJumpsAndJumpsBackIsMarked) {
  const Scene& s = scene();
  const MappingConfig c;
  Odometry odometry(c.registration, c.motion, c.variance);
  std::vector<Keyframe> keyframes;
  for (int i = 0; i < 12; ++i) {
    const RegistrationCloud scan = s.scan(i);
    const OdometryStep step = odometry.track(scan, i == 7 ? 0.64 : 0.1 * i, keyframes);
    EXPECT_FALSE(step.degraded) << "scan " << i;
    EXPECT_LT(translationError(step.T_world_scan, s.truth[i]), 0.05) << "scan " << i;
    EXPECT_EQ(step.speed_jump, i == 8) << "scan " << i;
    EXPECT_EQ(step.previous_speed_jump, i == 8) << "scan " << i;
    EXPECT_EQ(step.degenerate, i == 8) << "scan " << i;
    addKeyframe(keyframes, odometry, i, step, scan);
  }
}

// The simulator's drive starts from rest, or moving (a recording cut from a longer one): the
// first step of a 10 Hz drive at start_speed 6 m/s is 0.6 m, from rest a few centimetres.
TEST(Simulator, ADriveStartsFromRestOrAtItsStartSpeed) {
  sim::LidarSimOptions o;
  o.route = sim::SimRoute::Drive;
  o.scans = 3;
  const auto from_rest = sim::simulatedTrajectory(o);
  EXPECT_LT(translationError(from_rest[0], from_rest[1]), 0.05);
  o.start_speed = 6.0;
  const auto moving = sim::simulatedTrajectory(o);
  EXPECT_NEAR(translationError(moving[0], moving[1]), 0.6, 0.02);
  EXPECT_NEAR(translationError(moving[1], moving[2]), 0.6, 0.04);
}

// Normal-space sampling keeps the points that fix the along-track direction: 40 pole points
// among 20,000 ground points survive a subsample to 700 (uniform sampling would keep about 1).
TEST(Registration, SubsamplingKeepsTheFewPointsThatConstrainADirection) {
  Cloud::Ptr cloud(new Cloud);
  for (int i = 0; i < 20000; ++i) {
    PointT p;
    p.x = static_cast<float>(i % 200) * 0.2f, p.y = static_cast<float>(i / 200) * 0.2f, p.z = 0.0f;
    cloud->push_back(p);
  }
  for (int i = 0; i < 40; ++i) {  // a vertical pole, radius 0.15 m
    PointT p;
    const double a = 0.5 * i;
    p.x = static_cast<float>(20 + 0.15 * std::cos(a)), p.y = static_cast<float>(10 + 0.15 * std::sin(a));
    p.z = static_cast<float>(0.5 + 0.1 * i);
    cloud->push_back(p);
  }
  const RegistrationCloud sampled = subsampleCloud(prepareCloud(cloud, 20), 700);
  ASSERT_EQ(sampled.points->size(), 700u);
  int pole = 0;
  for (const PointT& p : *sampled.points) pole += p.z > 0.25f;
  EXPECT_GE(pole, 35);
}

// Degeneracy: between two parallel walls on flat ground nothing fixes the along-corridor
// direction, and the registration says so (weakest constraint near 0, direction along x); the
// simulated town constrains every direction.
TEST(Registration, DetectsADegenerateCorridor) {
  Cloud::Ptr corridor(new Cloud);
  for (int i = 0; i < 200; ++i)
    for (int j = 0; j < 20; ++j) {
      PointT p;
      p.x = static_cast<float>(-20 + 0.2 * i);
      p.y = static_cast<float>(-2 + 0.2 * j), p.z = -1.5f;
      corridor->push_back(p);  // floor
      p.y = -2.0f, p.z = static_cast<float>(-1.5 + 0.15 * j);
      corridor->push_back(p);  // left wall
      p.y = 2.0f;
      corridor->push_back(p);  // right wall
    }
  const MappingConfig c;
  Registration registration(c.registration);
  const RegistrationCloud cloud = prepareCloud(corridor, c.registration.covariance_neighbors);
  registration.setTarget(cloud);
  const RegistrationResult r = registration.align(subsampleCloud(cloud, 700), Eigen::Isometry3d::Identity());
  EXPECT_LT(r.weakest_constraint, 0.01);
  EXPECT_GT(std::abs(r.weakest_direction.x()), 0.99);

  const Scene& s = scene();
  registration.setTarget(s.scan(0));
  const RegistrationResult town = registration.align(subsampleCloud(s.scan(1), 700), s.truth[1]);
  EXPECT_GT(town.weakest_constraint, 3 * c.registration.min_constraint);
}

// After a back-end solve moves the world, the motion model follows: correct() moves its last
// pose, so the next scan is predicted in the new frame.
TEST(Odometry, ACorrectionMovesTheTrackingState) {
  const Scene& s = scene();
  const MappingConfig c;
  Odometry odometry(c.registration, c.motion, c.variance);
  std::vector<Keyframe> keyframes;
  const Eigen::Isometry3d T_new_old = makeIsometry(expSO3(Eigen::Vector3d(0, 0, 0.2)), Eigen::Vector3d(3, -2, 0));
  for (int i = 0; i < 8; ++i) {
    const RegistrationCloud scan = s.scan(i);
    const OdometryStep step = odometry.track(scan, 0.1 * i, keyframes);
    const Eigen::Isometry3d expected = i < 5 ? s.truth[i] : T_new_old * s.truth[i];
    EXPECT_LT(translationError(step.T_world_scan, expected), 0.05) << "scan " << i;
    keyframes.push_back({i, step.T_world_scan, scan, odometry.travelled()});
    if (i == 4) {  // the "solve": every keyframe and the tracking state move to the new world
      for (Keyframe& kf : keyframes) kf.T_world = T_new_old * kf.T_world;
      odometry.correct(T_new_old);
    }
    odometry.submapChanged();
  }
}

// A revisit: the second lap's keyframe near a first-lap one, with the second lap's estimate off by
// 0.8 m and 3 degrees. The loop is accepted and its transform is the true one, not the estimate's.
TEST(LoopCloser, AcceptsARevisitWithTheTrueTransformAndTriesAPairOnce) {
  const Scene& s = scene();
  const int n = static_cast<int>(s.truth.size());
  const int half = n / 2;  // two laps
  MappingConfig c;
  LoopCloser closer(c.loop_closure, c.registration, c.variance);
  const Eigen::Isometry3d drift =
      makeIsometry(expSO3(Eigen::Vector3d(0, 0, 3 * M_PI / 180)), Eigen::Vector3d(0.6, -0.5, 0.1));
  std::vector<Keyframe> keyframes;
  double travelled = 0.0;
  const int k0 = 12, q = half + k0;  // the same place on both laps
  for (int i = 0; i <= q; ++i) {
    if (i > 0) travelled += (s.truth[i].translation() - s.truth[i - 1].translation()).norm();
    const bool needed = std::abs(i - k0) <= c.loop_closure.submap_half_window || i == q;
    keyframes.push_back(
        {i, i >= half ? drift * s.truth[i] : s.truth[i], needed ? s.scan(i) : RegistrationCloud{}, travelled});
    closer.addKeyframe(i, keyframes.back());
  }
  ASSERT_EQ(q % c.loop_closure.every_keyframes, 0);
  std::vector<LoopAttempt> attempts;
  ASSERT_TRUE(closer.search(q, keyframes, true, attempts));
  ASSERT_EQ(attempts.size(), 1u);
  EXPECT_TRUE(attempts[0].accepted) << attempts[0].reason;
  ASSERT_EQ(closer.loops().size(), 1u);
  const KeyframeEdge& loop = closer.loops()[0];
  EXPECT_EQ(loop.kf_b, q);
  const Eigen::Isometry3d T_true = s.truth[loop.kf_a].inverse() * s.truth[q];
  EXPECT_LT(translationError(loop.T_a_b, T_true), 0.05);
  EXPECT_LT(logSO3((loop.T_a_b.inverse() * T_true).linear()).norm(), 0.5 * M_PI / 180);
  // The same pair is not tried again (a second search goes to the next candidate); a query that is
  // not every Nth keyframe is not searched.
  closer.search(q, keyframes, true, attempts);
  ASSERT_EQ(attempts.size(), 2u);
  EXPECT_NE(attempts[1].candidate_scan, attempts[0].candidate_scan);
  closer.search(q - 1, keyframes, true, attempts);
  EXPECT_EQ(attempts.size(), 2u);
}

// Each fix goes to the keyframe nearest in time within the gap, as a brute-force search finds.
TEST(GnssMatching, NearestKeyframeInTimeAsABruteForceSearch) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> times;
  for (double t = 10.0; times.size() < 300; t += 0.05 + 0.3 * u(rng)) times.push_back(t);
  std::vector<TimedFix> fixes;
  for (int k = 0; k < 500; ++k) {
    TimedFix f;
    f.time = 5.0 + (times.back() + 10.0) * u(rng);
    f.line = k + 2;
    f.fix.enu = Eigen::Vector3d(k, 0, 0);
    fixes.push_back(f);
  }
  const double max_gap = 0.1;
  const FixMatches m = matchFixes(fixes, times, max_gap);
  int matched = 0;
  size_t next = 0;
  for (const TimedFix& f : fixes) {
    int best = -1;
    for (size_t k = 0; k < times.size(); ++k)
      if (std::abs(times[k] - f.time) <= max_gap &&
          (best < 0 || std::abs(times[k] - f.time) < std::abs(times[best] - f.time)))
        best = static_cast<int>(k);
    if (best < 0) continue;
    ++matched;
    ASSERT_LT(next, m.fixes.size());
    EXPECT_EQ(m.fixes[next].enu.x(), f.fix.enu.x());  // in input order
    EXPECT_NEAR(std::abs(times[m.fixes[next].node] - f.time), std::abs(times[best] - f.time), 1e-12);
    ++next;
  }
  EXPECT_EQ(static_cast<int>(m.fixes.size()), matched);
  EXPECT_EQ(m.unmatched, 500 - matched);
  ASSERT_EQ(static_cast<int>(m.unmatched_reasons.size()), m.unmatched);
  int outside = 0;
  for (const TimedFix& f : fixes) outside += f.time < times.front() - max_gap || f.time > times.back() + max_gap;
  int said_outside = 0;
  for (const std::string& r : m.unmatched_reasons)
    said_outside += r.find("outside the scans' time range") != std::string::npos;
  EXPECT_EQ(said_outside, outside);
  EXPECT_GT(outside, 0);
  EXPECT_GT(m.unmatched, outside);  // gaps between keyframes too
}

// Keyframes where they are, attached scans through their keyframe, a missing scan interpolated
// in time, the ends held at the nearest known pose.
TEST(KeyframeGraph, ScanPosesFromKeyframesAttachmentsAndInterpolation) {
  std::vector<Keyframe> keyframes(2);
  keyframes[0].scan = 1;
  keyframes[0].T_world = makeIsometry(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 0));
  keyframes[1].scan = 4;
  keyframes[1].T_world = makeIsometry(expSO3(Eigen::Vector3d(0, 0, 0.4)), Eigen::Vector3d(4, 0, 0));
  std::map<int, ScanAttachment> attached;
  attached[2] = {0, makeIsometry(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1, 1, 0))};
  const std::vector<double> times = {0.0, 1.0, 2.0, 2.5, 4.0, 5.0};  // scans 0, 3, 5 unknown
  const std::vector<Eigen::Isometry3d> T = scanPoses(keyframes, attached, times);
  ASSERT_EQ(T.size(), 6u);
  EXPECT_TRUE(T[1].isApprox(keyframes[0].T_world));
  EXPECT_TRUE(T[4].isApprox(keyframes[1].T_world));
  EXPECT_TRUE(T[2].translation().isApprox(Eigen::Vector3d(1, 1, 0)));
  EXPECT_TRUE(T[0].isApprox(T[1]));  // held at the start
  EXPECT_TRUE(T[5].isApprox(T[4]));  // and at the end
  // Scan 3 at t = 2.5 between scan 2 (t = 2) and scan 4 (t = 4): a quarter of the way.
  EXPECT_TRUE(T[3].translation().isApprox(0.75 * T[2].translation() + 0.25 * T[4].translation()));
  EXPECT_NEAR(logSO3(T[3].linear()).z(), 0.25 * 0.4, 1e-12);
}

TEST(KeyframeGraph, EdgeInformationAndTheGraphOfKeyframes) {
  VarianceConfig v;
  const Matrix6d info = edgeInformation(v, 0.01, 20, 2.0);
  const double st2 = 2.0 * std::max(v.min_translation_variance, v.translation_scale * 0.01 / 20);
  for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(info(k, k), 1.0 / st2);
  for (int k = 3; k < 6; ++k) EXPECT_DOUBLE_EQ(info(k, k), 1.0 / (st2 * v.rotation_per_translation));
  EXPECT_EQ((info - Matrix6d(info.diagonal().asDiagonal())).norm(), 0.0);
  // A fitness below the floor: the floor.
  EXPECT_DOUBLE_EQ(edgeInformation(v, 1e-9, 20, 1.0)(0, 0), 1.0 / v.min_translation_variance);
  // Ten times the matches: a tenth of the variance.
  EXPECT_DOUBLE_EQ(edgeInformation(v, 0.2, 200, 1.0)(0, 0), 10 * edgeInformation(v, 0.2, 20, 1.0)(0, 0));

  std::vector<Keyframe> keyframes(3);
  for (int k = 0; k < 3; ++k)
    keyframes[k].scan = 10 * k + 3, keyframes[k].T_world.translation() = Eigen::Vector3d(k, 0, 0);
  const std::vector<KeyframeEdge> odometry = {{0, 1, keyframes[1].T_world, info}, {1, 2, keyframes[1].T_world, info}};
  const std::vector<KeyframeEdge> loops = {{0, 2, keyframes[2].T_world, info}};
  const PoseGraph g = keyframePoseGraph(keyframes, odometry, loops);
  ASSERT_EQ(g.numNodes(), 3);
  ASSERT_EQ(g.numEdges(), 3);
  EXPECT_EQ(g.nodes()[2].id, 23);
  EXPECT_EQ(g.edges()[2].kind, EdgeKind::Loop);
  EXPECT_EQ(g.edges()[0].kind, EdgeKind::Odometry);
  EXPECT_EQ(g.edges()[2].from, 0);
  EXPECT_EQ(g.edges()[2].to, 2);
}

// Spilled clouds come back bit for bit, from a store that took them over from another without
// reading them (a chunk's clouds joining the run's), and the store's memory holds no points.
TEST(KeyframeClouds, SpilledCloudsReadBackBitForBit) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-50.f, 50.f);
  std::vector<Cloud::Ptr> clouds;
  for (int k = 0; k < 5; ++k) {
    Cloud::Ptr c(new Cloud);
    for (int i = 0; i < 1000 * (k + 1); ++i) {
      PointT p;
      p.x = u(rng), p.y = u(rng), p.z = u(rng), p.intensity = u(rng);
      c->push_back(p);
    }
    clouds.push_back(c);
  }
  KeyframeClouds chunk, run, memory;
  chunk.spill();
  run.spill();
  for (const Cloud::Ptr& c : clouds) chunk.push_back(c), memory.push_back(c);
  for (size_t k = 0; k < chunk.size(); ++k) run.append(chunk, k);
  chunk = KeyframeClouds();  // the chunk's store is gone; its file lives on with the entries
  ASSERT_EQ(run.size(), clouds.size());
  for (size_t k = 0; k < clouds.size(); ++k) {
    const Cloud::Ptr back = run[k];
    EXPECT_NE(back.get(), clouds[k].get());  // read back, not the cloud that was added
    ASSERT_EQ(back->size(), clouds[k]->size());
    for (size_t i = 0; i < back->size(); ++i) {
      EXPECT_EQ(back->points[i].x, clouds[k]->points[i].x);
      EXPECT_EQ(back->points[i].y, clouds[k]->points[i].y);
      EXPECT_EQ(back->points[i].z, clouds[k]->points[i].z);
      EXPECT_EQ(back->points[i].intensity, clouds[k]->points[i].intensity);
    }
    EXPECT_EQ(memory[k].get(), clouds[k].get());  // not spilled: the same cloud
  }
}

// A keyframe's registration cloud spilled comes back bit for bit, from a copy of the keyframe
// too (a chunk's keyframes joining the run's), and the keyframe then holds no points.
TEST(Keyframe, SpilledRegistrationCloudReadsBackBitForBit) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(-50.f, 50.f);
  Cloud::Ptr points(new Cloud);
  for (int i = 0; i < 3000; ++i) {
    PointT p;
    p.x = u(rng), p.y = u(rng), p.z = u(rng), p.intensity = u(rng);
    points->push_back(p);
  }
  const RegistrationCloud original = prepareCloud(points, 10);
  auto file = std::make_shared<SpillFile>("registration clouds", "scale.spill_registration_clouds=false");
  Keyframe first, kf;
  first.registration_cloud = prepareCloud(points, 5);  // another cloud before it in the file
  first.spillCloud(file);
  kf.registration_cloud = original;
  kf.spillCloud(file);
  EXPECT_FALSE(kf.registration_cloud.points);
  kf.spillCloud(file);  // a second spill is a no-op
  const Keyframe copy = kf;
  kf = Keyframe();
  const RegistrationCloud back = copy.cloud();
  ASSERT_EQ(back.points->size(), original.points->size());
  ASSERT_EQ(back.covariances->size(), original.covariances->size());
  for (size_t i = 0; i < back.points->size(); ++i) {
    EXPECT_EQ(back.points->points[i].x, original.points->points[i].x);
    EXPECT_EQ(back.points->points[i].intensity, original.points->points[i].intensity);
    EXPECT_EQ((*back.covariances)[i], (*original.covariances)[i]);
  }
  EXPECT_EQ(first.cloud().points->size(), points->size());
}

}  // namespace
}  // namespace barymap::frontend
