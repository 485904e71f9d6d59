// Back end (internal): a supernodal multifrontal Cholesky factorisation of BlockSystem's normal
// equations, built for pose graphs: the default factorisation of the linear stages, the
// refinement and the GNSS fusion (factorization.hpp).
//
// Why not only CHOLMOD: on pose graphs the work per supernode is small, and CHOLMOD's per-call
// overheads (a BLAS call per supernode pair, OpenMP regions, a scalar symbolic analysis per
// factorisation) cost more than the arithmetic (docs/design.md, factorisation). Here the
// symbolic analysis works on the block graph (B^2 times smaller than the scalar matrix) and is
// shared by every block size, so one analysis serves all stages of a solve; small fronts are factored by a fused kernel
// without call overhead and large ones by LAPACK/BLAS; two threads share the elimination tree's tasks (whole subtrees,
// and the supernodes above them as their children are done), and the triangular solves the subtrees. Results do not
// depend on which thread did what.
#pragma once

#include "block_system.hpp"

#include <Eigen/Core>

#include <atomic>
#include <cstdlib>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace barymap::backend::detail {

// The symbolic factorisation of a block pattern: the fill-reducing elimination order (AMD on the
// block graph, then postordered along the elimination tree), the relaxed supernodes and their
// row structure. It depends on the block graph only, not on the block size or the values.
class BlockSymbolic {
 public:
  explicit BlockSymbolic(const BlockSystem& pattern);

  struct Supernode {
    int first = 0, last = 0;           // elimination columns [first, last)
    int rows_begin = 0, rows_end = 0;  // into rows(): the row blocks below, ascending
    int parent = -1;                   // supernode, -1 for a root
    int num_children = 0;
  };
  int numBlocks() const { return n_; }
  const std::vector<Supernode>& supernodes() const { return supernodes_; }
  // perm()[k]: the block eliminated k-th.
  const std::vector<int>& perm() const { return perm_; }
  const std::vector<int>& rows() const { return rows_; }
  // For supernode s, the positions of its rows in its parent's front (ascending).
  const std::vector<int>& relative() const { return relative_; }

  // Where each stored block of the pattern lands: supernode, local row and column block.
  struct Entry {
    int column_block;  // column block of the stored upper triangle (original numbering)
    int slot;          // row-block slot in that column, -1 for the diagonal block
    int local_row, local_col;
    bool transposed;  // the front block is the stored block's transpose
  };
  const std::vector<Entry>& entries() const { return entries_; }
  const std::vector<int>& entriesStart() const { return entries_start_; }  // per supernode

  long long factorBlocks() const { return factor_blocks_; }  // stored L blocks (with zeros)
  const std::vector<int>& childStart() const { return child_start_; }
  const std::vector<int>& children() const { return children_; }

  // The schedule for two threads. A task is either a whole subtree of the supernodal
  // elimination tree (its supernodes contiguous in postorder, [begin, root]) or one supernode
  // above the subtrees (a "top" task, ready when its children's tasks are done). The threads
  // take tasks as they come free, a ready top task first, by priority (the longest path of
  // work from the task to the root of its tree), so the split adapts to how fast each thread
  // really runs (a static split into two subtrees left one thread idle for long).
  struct Task {
    int begin = 0, root = 0;  // supernodes [begin, root]; begin == root for a top task
    bool subtree = true;
    int parent = -1;       // the top task waiting for this one, -1 for none
    int num_children = 0;  // tasks this one waits for
    double cost = 0.0;
    double priority = 0.0;  // its cost and that of the top tasks above it
  };
  // The subtree tasks first, by priority, then the top tasks in postorder.
  const std::vector<Task>& tasks() const { return tasks_; }
  int numSubtreeTasks() const { return num_subtree_tasks_; }
  // The solve's forward pass adds each subtree task's contributions to the top tasks' rows in
  // a buffer of the task's own, summed in task order afterwards, so that the result does not
  // depend on which thread did which task. Per subtree task t, the top rows it touches are
  // taskTopRows()[taskTopStart()[t] .. taskTopStart()[t + 1]) (block columns, as met); per
  // entry k of rows(), its slot in that list, or -1 for a row inside the task's own subtree.
  const std::vector<int>& taskTopStart() const { return task_top_start_; }
  const std::vector<int>& taskTopRows() const { return task_top_rows_; }
  const std::vector<int>& rowSlot() const { return row_slot_; }
  // Blocks squared: the largest update matrix, and what one thread's stack may hold (the
  // updates kept for top tasks, nr (nr + 1) / 2 blocks each, plus the largest peak inside a
  // subtree).
  long long maxUpdateBlocks() const { return max_update_; }
  long long stackBlocks() const { return stack_blocks_; }
  // Estimated work (blocks cubed) done by one thread, and with two (the critical path or half the
  // work, whichever is larger).
  double serialCost() const { return serial_cost_; }
  double parallelCost() const { return parallel_cost_; }

 private:
  int n_ = 0;
  std::vector<int> perm_;
  std::vector<Supernode> supernodes_;
  std::vector<int> rows_;
  std::vector<int> relative_;
  std::vector<Entry> entries_;
  std::vector<int> entries_start_;
  long long factor_blocks_ = 0;
  std::vector<int> child_start_, children_;
  std::vector<Task> tasks_;
  int num_subtree_tasks_ = 0;
  std::vector<int> task_top_start_, task_top_rows_, row_slot_;
  long long max_update_ = 0, stack_blocks_ = 0;
  double serial_cost_ = 0.0, parallel_cost_ = 0.0;

  void makeSchedule();
};

// Numeric factorisation N = L L^T on a BlockSymbolic, and solves with it.
class BlockCholesky {
 public:
  // The symbolic factorisation may be shared by several factorisations (one per stage).
  explicit BlockCholesky(std::shared_ptr<const BlockSymbolic> symbolic);

  // Sizes the buffers for systems of up to this block size, so that a sequence of
  // factorisations with growing block sizes touches fresh memory once.
  void reserve(int block_size);
  // Factors the system's matrix; false (and error()) when it is not positive definite.
  bool factorize(const BlockSystem& system);
  // Solves N X = B with the last successful factorisation.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const;
  const std::string& error() const { return error_; }

 private:
  // A buffer that grows without keeping or zeroing its content. Its memory comes from, and goes
  // back to, a small process-wide pool (block_cholesky.cpp), so that the next factorisation
  // finds it already mapped.
  class Buffer {
   public:
    Buffer() = default;
    Buffer(const Buffer&) = delete;
    Buffer& operator=(const Buffer&) = delete;
    ~Buffer();
    void reserve(size_t n);
    double* get() const { return data_; }

   private:
    double* data_ = nullptr;
    size_t capacity_ = 0;
  };
  std::shared_ptr<const BlockSymbolic> symbolic_;
  int B_ = 0;
  bool factored_ = false;
  struct Context {  // one per thread
    Buffer update;  // the update matrix of the supernode being factored
    Buffer stack;   // pending update matrices
    size_t top = 0;
    std::vector<int> kept;  // supernodes whose updates wait for a top task, bottom first
    std::string error;
  };
  // Pops the kept updates at the top of the stack that their top tasks have read.
  void releaseConsumed(Context& ctx);
  // Factors the tasks this thread takes, as context k, until none are left.
  void runTasks(int k, const BlockSystem& system);
  template <int kB>
  Eigen::MatrixXd solveFor(const Eigen::MatrixXd& B) const;
  template <int kB>
  void factorTask(int k, const BlockSymbolic::Task& task, const BlockSystem& system);

  Buffer L_;                                       // per supernode: its (m x w) column panel, column major
  std::vector<long long> offset_;                  // per supernode, into L_
  std::vector<size_t> update_offset_;              // per supernode, where its update is on its stack
  std::vector<int> update_owner_;                  // per supernode, the context whose stack holds it
  std::unique_ptr<std::atomic<bool>[]> consumed_;  // per supernode, its update has been read
  int consumed_size_ = 0;
  Context contexts_[2];
  struct Progress;  // the ready tasks of the factorisation running
  Progress* progress_ = nullptr;
  std::string error_;
};

}  // namespace barymap::backend::detail
