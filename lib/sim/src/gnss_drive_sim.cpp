// Simulation: GNSS drives.
#include <barymap/sim/gnss_drive_sim.hpp>

#include <barymap/backend/se3.hpp>

#include <cmath>
#include <random>

namespace barymap::sim {

using namespace barymap::backend;

GnssDrive simulateGnssDrive(const GnssDriveOptions& o) {
  std::mt19937 rng(o.seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  GnssDrive d;
  const int poses = static_cast<int>(o.length / o.step) + 1;
  // Heading follows a slowly varying turn rate; altitude a gentle random walk.
  double heading = M_PI * u(rng), turn = 0.0, climb = 0.0;
  Eigen::Vector3d p(100 * u(rng), 100 * u(rng), 0.0);
  for (int k = 0; k < poses; ++k) {
    const double pitch = std::atan(climb);
    const Eigen::Matrix3d R =
        (Eigen::AngleAxisd(heading, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(-pitch, Eigen::Vector3d::UnitY()))
            .toRotationMatrix();
    d.truth_enu.push_back(makeIsometry(R, p));
    turn = 0.97 * turn + 0.004 * n(rng);
    turn = std::clamp(turn, -0.08, 0.08);
    climb = std::clamp(0.98 * climb + 0.002 * n(rng), -0.05, 0.05);
    heading += turn * o.step;
    p += o.step * (R * Eigen::Vector3d::UnitX());
  }
  const bool per_axis = o.sigma_roll_pitch > 0 && o.sigma_yaw > 0;
  const Eigen::Vector3d sigma_r = per_axis ? Eigen::Vector3d(o.sigma_roll_pitch, o.sigma_roll_pitch, o.sigma_yaw)
                                           : Eigen::Vector3d::Constant(o.sigma_rotation);
  std::vector<Eigen::Isometry3d> measured;
  for (int k = 0; k + 1 < poses; ++k) {
    Vector6d xi;
    for (int a = 0; a < 3; ++a) xi[a] = o.sigma_translation * n(rng);
    for (int a = 0; a < 3; ++a) xi[3 + a] = sigma_r[a] * n(rng);
    measured.push_back(d.truth_enu[k].inverse() * d.truth_enu[k + 1] * expSE3(xi));
  }
  Matrix6d info = Matrix6d::Zero();
  info.diagonal() << Eigen::Vector3d::Constant(1.0 / (o.sigma_translation * o.sigma_translation)),
      sigma_r.cwiseProduct(sigma_r).cwiseInverse();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();  // an arbitrary local frame
  d.graph.addNode(0, T);
  for (int k = 1; k < poses; ++k) {
    T = T * measured[k - 1];
    d.graph.addNode(k, T);
  }
  for (int k = 0; k + 1 < poses; ++k) d.graph.addEdge(k, k + 1, measured[k], info, EdgeKind::Odometry);
  const int every = std::max(1, static_cast<int>(std::round(o.fix_every / o.step)));
  for (int k = 0; k < poses; k += every) {
    GnssFix f;
    f.node = k;
    f.enu = d.truth_enu[k].translation() + Eigen::Vector3d(o.sigma_h * n(rng), o.sigma_h * n(rng), o.sigma_v * n(rng));
    f.sigma_h = o.sigma_h;
    f.sigma_v = o.sigma_v;
    d.fixes.push_back(f);
  }
  return d;
}

}  // namespace barymap::sim
