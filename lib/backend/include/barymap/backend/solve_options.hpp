// Back end: what a solve is asked to do (the method as data). solve.hpp and gnss.hpp take it.
#pragma once

#include <barymap/backend/old_names.hpp>

#include <string>

namespace barymap::backend {

// Modes:
//  * Mode::Linear (default): the accurate linear solver. Three sparse linear solves on the
//    paper's virtual-node / barycentric equations, information weighted, no nonlinear iteration.
//  * Mode::Paper: the paper's method as written (one joint solve of A p_acc = 0 with one
//    variance per edge, node axes of length rho, rho from the quartic J1 + J2, frames by SVD).
// Either can be followed by `refine_iterations` Gauss-Newton steps on SE(3).
enum class Mode { Linear, Paper };
const char* toString(Mode mode);
// Parses "linear" or "paper"; throws std::invalid_argument otherwise.
Mode parseMode(const std::string& text);

// The sparse Cholesky factorisation of the normal equations (as GTSAM's linear solver type).
//  * Auto: the block Cholesky, the faster in every mode (docs/benchmarks.md); the paper mode keeps
//    CHOLMOD, with which its published results were made: its one-shot system is so poorly
//    conditioned that the two agree only to about seven digits there;
//  * BlockCholesky: barymap's supernodal block Cholesky, on two threads;
//  * Cholmod: SuiteSparse's CHOLMOD.
enum class LinearSolverType { Auto, BlockCholesky, Cholmod };
const char* toString(LinearSolverType type);
// Parses "auto", "block" or "cholmod"; throws std::invalid_argument otherwise.
LinearSolverType parseLinearSolverType(const std::string& text);

struct SolveOptions {
  Mode mode = Mode::Linear;
  LinearSolverType linear_solver = LinearSolverType::Auto;
  // Index of the anchor node; its input pose is kept and the solution is expressed in the input
  // frame. Default: node 0 (the first node added).
  int anchor_index = 0;
  // Gauss-Newton iterations on SE(3) after the linear solution (0 = none).
  int refine_iterations = 0;
  // Refinement stops when the relative decrease of the objective falls below this (the 7th
  // digit of 0.5 chi2 by default).
  double refine_relative_tolerance = 1e-6;
  // Linear mode: weight of the prior that ties each free frame to the rotation of the first
  // stage, relative to the pull of the node's translation rows (docs/design.md, stage 2).
  double frame_prior_weight = 0.015;
  // Linear mode: how many times stage 2 is solved, the prior re-centred each time on the frames
  // of the previous solve (a fixed-point iteration, one more triangular solve a round).
  // 1 = stage 1's frames only.
  int frame_prior_rounds = 1;
};

}  // namespace barymap::backend

// The old names (old_names.hpp).
namespace barymap {
using LinearSolverType BARYMAP_OLD_NAME(LinearSolverType) = backend::LinearSolverType;
using Mode BARYMAP_OLD_NAME(Mode) = backend::Mode;
using SolveOptions BARYMAP_OLD_NAME(SolveOptions) = backend::SolveOptions;
using backend::parseLinearSolverType;
using backend::parseMode;
using backend::toString;
}  // namespace barymap
