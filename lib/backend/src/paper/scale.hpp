// Back end (internal): the map scale rho (paper, section 5, Processes 2 and 3).
//
// With the anchor's virtual axes of length rho, every solved coordinate is affine in rho:
// p(rho) = rho * alpha + beta. The errors J1 (virtual axes of unit length) and J2 (edge lengths
// equal to |t_ij|) are then quartics in rho; rho minimises J = J1 + J2, found among the real
// roots of the cubic dJ/drho = 0 by the second derivative.
#pragma once

#include <Eigen/Core>

#include <array>
#include <vector>

namespace barymap::backend {

struct Quartic {
  std::array<double, 5> c{};  // J(rho) = c[0] + c[1] rho + c[2] rho^2 + c[3] rho^3 + c[4] rho^4
  double operator()(double rho) const;
  double derivative(double rho) const;
  double secondDerivative(double rho) const;
  // Adds (|rho * alpha + beta|^2 - length^2)^2.
  void addSquaredLengthError(const Eigen::Vector3d& alpha, const Eigen::Vector3d& beta, double length);
};

// Real roots of a x^3 + b x^2 + c x + d = 0 (degree drops gracefully when a, b vanish).
std::vector<double> realCubicRoots(double a, double b, double c, double d);

struct ScaleChoice {
  bool ok = false;
  double rho = 1.0;
  std::vector<double> stationary_points;  // real roots of dJ/drho
};

// The real root of J' with J'' > 0 and the smallest J. ok = false when no minimum exists.
ScaleChoice minimiseQuartic(const Quartic& J);

}  // namespace barymap::backend
