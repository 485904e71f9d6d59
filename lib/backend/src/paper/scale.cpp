// Back end: the map scale rho from the quartic J1 + J2.
#include "paper/scale.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace barymap::backend {

double Quartic::operator()(double x) const { return (((c[4] * x + c[3]) * x + c[2]) * x + c[1]) * x + c[0]; }
double Quartic::derivative(double x) const { return ((4 * c[4] * x + 3 * c[3]) * x + 2 * c[2]) * x + c[1]; }
double Quartic::secondDerivative(double x) const { return (12 * c[4] * x + 6 * c[3]) * x + 2 * c[2]; }

void Quartic::addSquaredLengthError(const Eigen::Vector3d& alpha, const Eigen::Vector3d& beta, double length) {
  // |rho a + b|^2 - L^2 = A rho^2 + B rho + C
  const double A = alpha.squaredNorm();
  const double B = 2.0 * alpha.dot(beta);
  const double C = beta.squaredNorm() - length * length;
  c[4] += A * A;
  c[3] += 2 * A * B;
  c[2] += B * B + 2 * A * C;
  c[1] += 2 * B * C;
  c[0] += C * C;
}

std::vector<double> realCubicRoots(double a, double b, double c, double d) {
  std::vector<double> roots;
  const double scale = std::max({std::abs(a), std::abs(b), std::abs(c), std::abs(d)});
  if (scale == 0.0) return roots;
  const double eps = 1e-14 * scale;
  if (std::abs(a) <= eps) {
    if (std::abs(b) <= eps) {
      if (std::abs(c) > eps) roots.push_back(-d / c);
      return roots;
    }
    const double disc = c * c - 4 * b * d;
    if (disc < 0) return roots;
    const double s = std::sqrt(disc);
    const double q = -0.5 * (c + std::copysign(s, c));
    if (q != 0.0)
      roots.push_back(q / b), roots.push_back(d / q);
    else
      roots.push_back(0.0);
    return roots;
  }
  // Depressed cubic t^3 + p t + q = 0 with x = t - b / (3a).
  const double B = b / a, C = c / a, D = d / a;
  const double p = C - B * B / 3.0;
  const double q = 2.0 * B * B * B / 27.0 - B * C / 3.0 + D;
  const double shift = -B / 3.0;
  const double disc = q * q / 4.0 + p * p * p / 27.0;
  if (disc > 0) {
    const double s = std::sqrt(disc);
    roots.push_back(std::cbrt(-q / 2.0 + s) + std::cbrt(-q / 2.0 - s) + shift);
  } else if (p == 0.0) {
    roots.push_back(shift);
  } else {
    // Three real roots (trigonometric form).
    const double r = 2.0 * std::sqrt(-p / 3.0);
    const double arg = std::clamp(3.0 * q / (p * r), -1.0, 1.0);
    const double phi = std::acos(arg) / 3.0;
    for (int k = 0; k < 3; ++k) roots.push_back(r * std::cos(phi - 2.0 * M_PI * k / 3.0) + shift);
  }
  // Polish by Newton on the original cubic.
  for (double& x : roots) {
    for (int it = 0; it < 3; ++it) {
      const double f = ((a * x + b) * x + c) * x + d;
      const double df = (3 * a * x + 2 * b) * x + c;
      if (df == 0.0) break;
      x -= f / df;
    }
  }
  return roots;
}

ScaleChoice minimiseQuartic(const Quartic& J) {
  ScaleChoice choice;
  choice.stationary_points = realCubicRoots(4 * J.c[4], 3 * J.c[3], 2 * J.c[2], J.c[1]);
  double best = std::numeric_limits<double>::infinity();
  for (double rho : choice.stationary_points) {
    if (J.secondDerivative(rho) <= 0.0) continue;
    // The sign of rho only mirrors the map; the paper's scale is a length.
    if (rho <= 0.0) continue;
    const double value = J(rho);
    if (value < best) {
      best = value;
      choice.rho = rho;
      choice.ok = true;
    }
  }
  return choice;
}

}  // namespace barymap::backend
