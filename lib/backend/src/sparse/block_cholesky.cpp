// Back end (internal): supernodal multifrontal block Cholesky (see block_cholesky.hpp).
//
// Symbolic, on the block graph: AMD order, elimination tree (Liu), postorder, column counts and
// the supernodes' row structures by row subtrees, fundamental supernodes, then relaxed
// amalgamation (a child merges into its parent when the merged panel is small or gains few
// explicit zeros), then the two-thread schedule (makeSchedule).
// Numeric, per supernode in postorder: a dense front holding the supernode's columns and its rows
// below, assembled from the matrix and the children's update matrices (extend-add); the front is
// partially factored (Cholesky of the diagonal part, triangular solve below it, symmetric
// rank-k update of the rest); its columns are kept as the factor and the updated rest goes onto
// its thread's stack for the parent.
#include "block_cholesky.hpp"

#include "dense_kernels.hpp"
#include "threads.hpp"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <mutex>
#include <new>
#include <stdexcept>

extern "C" {
void dpotrf_(const char* uplo, const int* n, double* a, const int* lda, int* info);
void dtrsm_(const char* side, const char* uplo, const char* transa, const char* diag, const int* m, const int* n,
            const double* alpha, const double* a, const int* lda, double* b, const int* ldb);
void dsyrk_(const char* uplo, const char* trans, const int* n, const int* k, const double* alpha, const double* a,
            const int* lda, const double* beta, double* c, const int* ldc);
}

namespace barymap::backend::detail {

namespace {

// Relaxed amalgamation, in blocks (CHOLMOD's rule): merge when the merged supernode has at most
// kRelaxCols[0] columns, or at most kRelaxCols[k] columns and a fraction of explicit zeros below
// kRelaxZeros[k]. Tighter than CHOLMOD's scalar limits divided by a block size ({2, 6, 16} and
// {0.8, 0.1, 0.05}): the small kernel's tiles make small fronts cheap, so fewer explicit zeros
// to touch pay more than fewer, larger fronts (docs/benchmarks.md, block Cholesky).
constexpr int kRelaxCols[3] = {1, 3, 8};
constexpr double kRelaxZeros[3] = {0.3, 0.03, 0.01};

// Fronts with w * m below this go to the small kernel, larger ones to LAPACK/BLAS (a flat
// optimum, docs/benchmarks.md).
constexpr long long kBlasMinWork = 4096;
// The same in blocks for the schedule's cost model, which does not know the block size: w * m
// in blocks for B = 3.5 (B = 3: 334 -> 455, B = 4: 256).
constexpr double kLargeFrontBlocks = 334.0;

bool mergeWorthIt(long long cols, long long rows_below, long long zeros) {
  const double total = 0.5 * static_cast<double>(cols) * static_cast<double>(cols + 1) +
                       static_cast<double>(cols) * static_cast<double>(rows_below);
  const double z = static_cast<double>(zeros) / total;
  if (cols <= kRelaxCols[0]) return true;
  if (cols <= kRelaxCols[1]) return z < kRelaxZeros[0];
  if (cols <= kRelaxCols[2]) return z < kRelaxZeros[1];
  return z < kRelaxZeros[2];
}

// Update matrices wait on the stacks packed: their lower triangles only, column after column.
// Where column j (of n) starts, minus j, so that packed + packedColumn(j, n) indexes it by row.
inline size_t packedColumn(size_t j, size_t n) { return j * n - j * (j + 1) / 2; }
inline size_t packedSize(size_t n) { return n * (n + 1) / 2; }

// The one lock around BLAS calls when the BLAS is not reentrant (blasIsReentrant).
std::mutex& blasMutex() {
  static std::mutex m;
  return m;
}

// Dense partial factorisation of one front (DenseKernels::partialFactor): small fronts by the
// kernels for this CPU, without call overhead, large ones by LAPACK/BLAS.
int partialFactor(double* P, int m, int w, double* U) {
  if (static_cast<long long>(w) * m < kBlasMinWork) return denseKernels().partialFactor(P, m, w, U);
  // A BLAS that is not reentrant is called by one thread at a time.
  std::unique_lock<std::mutex> lock(blasMutex(), std::defer_lock);
  if (!blasIsReentrant()) lock.lock();
  int r = m - w;
  int info = 0;
  dpotrf_("L", &w, P, &m, &info);
  if (info != 0) return info > 0 ? info : 1;
  if (r > 0) {
    const double one = 1.0, minus_one = -1.0;
    dtrsm_("R", "L", "T", "N", &r, &w, &one, P, &m, P + w, &m);
    dsyrk_("L", "N", &r, &w, &minus_one, P + w, &m, &one, U, &r);
  }
  return 0;
}

}  // namespace

namespace {

// The block graph's adjacency, both directions, in compressed rows, each block renamed label[b].
struct Adjacency {
  std::vector<int> start, neighbours;
};

Adjacency relabelledAdjacency(const BlockSystem& pattern, const std::vector<int>& label) {
  const int n = pattern.numBlocks();
  const std::vector<int>& bstart = pattern.blockStart();
  const std::vector<int>& brows = pattern.blockRows();
  Adjacency g;
  g.start.assign(n + 1, 0);
  for (int J = 0; J < n; ++J)
    for (int k = bstart[J]; k < bstart[J + 1]; ++k) ++g.start[label[J] + 1], ++g.start[label[brows[k]] + 1];
  for (int j = 0; j < n; ++j) g.start[j + 1] += g.start[j];
  g.neighbours.resize(g.start[n]);
  std::vector<int> fill(g.start.begin(), g.start.end() - 1);
  for (int J = 0; J < n; ++J)
    for (int k = bstart[J]; k < bstart[J + 1]; ++k) {
      const int a = label[J], b = label[brows[k]];
      g.neighbours[fill[a]++] = b;
      g.neighbours[fill[b]++] = a;
    }
  return g;
}

// The elimination tree of the graph in its own numbering (Liu's algorithm, path compression):
// parent[j], -1 for a root.
std::vector<int> eliminationTree(const Adjacency& g) {
  const int n = static_cast<int>(g.start.size()) - 1;
  std::vector<int> parent(n, -1), ancestor(n, -1);
  for (int k = 0; k < n; ++k)
    for (int p = g.start[k]; p < g.start[k + 1]; ++p) {
      int i = g.neighbours[p];
      if (i >= k) continue;
      while (ancestor[i] != -1 && ancestor[i] != k) {
        const int next = ancestor[i];
        ancestor[i] = k;
        i = next;
      }
      if (ancestor[i] == -1) ancestor[i] = k, parent[i] = k;
    }
  return parent;
}

// A postorder of the forest (children in increasing order): post[k] is the k-th node visited.
std::vector<int> postorder(const std::vector<int>& parent) {
  const int n = static_cast<int>(parent.size());
  std::vector<int> head(n, -1), next(n, -1), post, stack;
  post.reserve(n);
  for (int j = n - 1; j >= 0; --j)
    if (parent[j] >= 0) next[j] = head[parent[j]], head[parent[j]] = j;
  for (int root = 0; root < n; ++root) {
    if (parent[root] >= 0) continue;
    stack.push_back(root);
    while (!stack.empty()) {
      const int j = stack.back();
      if (head[j] >= 0) {  // descend into the next unvisited child
        const int c = head[j];
        head[j] = next[c];
        stack.push_back(c);
      } else {
        post.push_back(j);
        stack.pop_back();
      }
    }
  }
  return post;
}

// The fundamental supernodes of a postordered elimination tree: columns [first[f], last[f]) and
// the row structure of each, struct(its last column), ascending in rows[rows_start[f] ..
// rows_start[f + 1]). Row k of L holds the columns met walking up the tree from k's neighbours
// below k (its row subtree): one walk per row counts every column's entries, a second lists the
// rows of the columns that end a supernode, in order, without sorting.
struct Fundamental {
  std::vector<int> first, last, rows_start, rows;
  long long numRows(int f) const { return rows_start[f + 1] - rows_start[f]; }
};

Fundamental fundamentalSupernodes(const Adjacency& g, const std::vector<int>& parent) {
  const int n = static_cast<int>(parent.size());
  std::vector<int> num_children(n, 0), count(n, 0), mark(n, -1);
  for (int k = 0; k < n; ++k)
    if (parent[k] >= 0) ++num_children[parent[k]];
  auto rowSubtree = [&](int k, auto&& visit) {
    mark[k] = k;
    for (int p = g.start[k]; p < g.start[k + 1]; ++p)
      for (int j = g.neighbours[p]; j < k && mark[j] != k; j = parent[j]) {
        mark[j] = k;
        visit(j);
      }
  };
  for (int k = 0; k < n; ++k) rowSubtree(k, [&](int j) { ++count[j]; });
  Fundamental fs;
  for (int j = 0; j < n; ++j) {
    const bool continues = j > 0 && parent[j - 1] == j && num_children[j] == 1 && count[j - 1] == count[j] + 1;
    if (!continues) fs.first.push_back(j);
  }
  const int nf = static_cast<int>(fs.first.size());
  fs.last.resize(nf);
  for (int f = 0; f < nf; ++f) fs.last[f] = f + 1 < nf ? fs.first[f + 1] : n;
  fs.rows_start.assign(nf + 1, 0);
  std::vector<int> slot(n, -1);
  for (int f = 0; f < nf; ++f) {
    fs.rows_start[f + 1] = fs.rows_start[f] + count[fs.last[f] - 1];
    slot[fs.last[f] - 1] = fs.rows_start[f];
  }
  fs.rows.resize(fs.rows_start[nf]);
  std::fill(mark.begin(), mark.end(), -1);
  for (int k = 0; k < n; ++k)
    rowSubtree(k, [&](int j) {
      if (slot[j] >= 0) fs.rows[slot[j]++] = k;
    });
  return fs;
}

// Relaxed amalgamation. Supernodes are visited in order; a finished one on top of the list that
// ends where the current one starts and is its child may merge into it. A merged supernode has
// the rows of its last fundamental part (`fund`).
struct Merged {
  int first, last, fund;
  long long zeros;  // explicit zeros its panel holds
};

std::vector<Merged> amalgamate(const Fundamental& fs, const std::vector<int>& parent) {
  const int nf = static_cast<int>(fs.first.size());
  std::vector<Merged> merged;
  merged.reserve(nf);
  for (int f = 0; f < nf; ++f) {
    Merged cur{fs.first[f], fs.last[f], f, 0};
    const long long nr = fs.numRows(f);
    while (!merged.empty()) {
      const Merged& c = merged.back();
      const int c_parent_col = parent[c.last - 1];
      if (c.last != cur.first || c_parent_col < cur.first || c_parent_col >= cur.last) break;
      const long long nc_c = c.last - c.first, nc = cur.last - cur.first;
      const long long zeros = c.zeros + cur.zeros + nc_c * (nc + nr - fs.numRows(c.fund));
      if (!mergeWorthIt(nc_c + nc, nr, zeros)) break;
      cur.first = c.first;
      cur.zeros = zeros;
      merged.pop_back();
    }
    merged.push_back(cur);
  }
  return merged;
}

}  // namespace

BlockSymbolic::BlockSymbolic(const BlockSystem& pattern) : n_(pattern.numBlocks()) {
  const int n = n_;
  const std::vector<int>& bstart = pattern.blockStart();
  const std::vector<int>& brows = pattern.blockRows();

  // Elimination order: AMD, then the postorder of its elimination tree (same fill, and each
  // subtree's columns contiguous). The tree of the postordered graph is the same tree, relabelled.
  const std::vector<int> amd = pattern.blockOrdering();
  std::vector<int> amd_of(n);
  for (int k = 0; k < n; ++k) amd_of[amd[k]] = k;
  const std::vector<int> post = postorder(eliminationTree(relabelledAdjacency(pattern, amd_of)));
  perm_.resize(n);
  std::vector<int> elim_of(n);
  for (int k = 0; k < n; ++k) perm_[k] = amd[post[k]], elim_of[perm_[k]] = k;
  const Adjacency eadj = relabelledAdjacency(pattern, elim_of);
  const std::vector<int> elim_parent = eliminationTree(eadj);
  const Fundamental fundamental = fundamentalSupernodes(eadj, elim_parent);
  const std::vector<Merged> merged = amalgamate(fundamental, elim_parent);

  // ---- The supernodes, their parents and rows' positions in the parents' fronts.
  const int ns = static_cast<int>(merged.size());
  std::vector<int> super_of;  // per elimination column: its supernode
  super_of.assign(n, 0);
  supernodes_.resize(ns);
  for (int s = 0; s < ns; ++s) {
    Supernode& sn = supernodes_[s];
    sn.first = merged[s].first;
    sn.last = merged[s].last;
    sn.rows_begin = static_cast<int>(rows_.size());
    const int f = merged[s].fund;
    rows_.insert(rows_.end(), fundamental.rows.begin() + fundamental.rows_start[f],
                 fundamental.rows.begin() + fundamental.rows_start[f + 1]);
    sn.rows_end = static_cast<int>(rows_.size());
    for (int j = sn.first; j < sn.last; ++j) super_of[j] = s;
    const long long nc = sn.last - sn.first;
    factor_blocks_ += nc * (nc + (sn.rows_end - sn.rows_begin));
  }
  auto localRow = [&](int s, int i) {  // position of elimination index i in supernode s's front
    const Supernode& sn = supernodes_[s];
    if (i >= sn.first && i < sn.last) return i - sn.first;
    const auto first = rows_.begin() + sn.rows_begin, last = rows_.begin() + sn.rows_end;
    const auto it = std::lower_bound(first, last, i);
    if (it == last || *it != i) throw std::logic_error("BlockSymbolic: row outside its parent's front");
    return (sn.last - sn.first) + static_cast<int>(it - first);
  };
  relative_.resize(rows_.size());
  for (int s = 0; s < ns; ++s) {
    Supernode& sn = supernodes_[s];
    const int pcol = elim_parent[sn.last - 1];
    sn.parent = pcol >= 0 ? super_of[pcol] : -1;
    if (sn.parent >= 0) {
      ++supernodes_[sn.parent].num_children;
      for (int k = sn.rows_begin; k < sn.rows_end; ++k) relative_[k] = localRow(sn.parent, rows_[k]);
    } else if (sn.rows_end != sn.rows_begin) {
      throw std::logic_error("BlockSymbolic: a root supernode with rows below");
    }
  }

  // Children lists (ascending) and the schedule.
  child_start_.assign(ns + 1, 0);
  for (int s = 0; s < ns; ++s)
    if (supernodes_[s].parent >= 0) ++child_start_[supernodes_[s].parent + 1];
  for (int s = 0; s < ns; ++s) child_start_[s + 1] += child_start_[s];
  children_.resize(child_start_[ns]);
  {
    std::vector<int> fill(child_start_.begin(), child_start_.end() - 1);
    for (int s = 0; s < ns; ++s)
      if (supernodes_[s].parent >= 0) children_[fill[supernodes_[s].parent]++] = s;
  }
  makeSchedule();

  // ---- Where the stored blocks of the pattern go.
  std::vector<Entry> all;
  all.reserve(static_cast<size_t>(n) + brows.size());
  std::vector<int> owner;
  owner.reserve(all.capacity());
  for (int C = 0; C < n; ++C) {
    const int c = elim_of[C];
    const int s = super_of[c];
    all.push_back({C, -1, c - supernodes_[s].first, c - supernodes_[s].first, false});
    owner.push_back(s);
    for (int k = bstart[C]; k < bstart[C + 1]; ++k) {
      const int r = elim_of[brows[k]];
      const int lo = std::min(r, c), hi = std::max(r, c);
      const int so = super_of[lo];
      all.push_back({C, k - bstart[C], localRow(so, hi), lo - supernodes_[so].first, hi == c});
      owner.push_back(so);
    }
  }
  entries_start_.assign(ns + 1, 0);
  for (int s : owner) ++entries_start_[s + 1];
  for (int s = 0; s < ns; ++s) entries_start_[s + 1] += entries_start_[s];
  entries_.resize(all.size());
  std::vector<int> fill(entries_start_.begin(), entries_start_.end() - 1);
  for (size_t e = 0; e < all.size(); ++e) entries_[fill[owner[e]]++] = all[e];
}

void BlockSymbolic::makeSchedule() {
  // Subtree tasks are found by splitting the costliest subtree at its root (the root becomes a
  // top task) until none holds more than kMaxTaskShare of the work: enough tasks for two threads
  // to balance what the cost model gets wrong (cache misses, page faults, the other thread
  // being busy), few enough that the top tasks, which run one supernode at a time, stay cheap.
  constexpr double kMaxTaskShare = 0.08;
  const int ns = static_cast<int>(supernodes_.size());
  std::vector<double> cost(ns), subtree(ns);
  for (int s = 0; s < ns; ++s) {
    const double nc = supernodes_[s].last - supernodes_[s].first;
    const double nr = supernodes_[s].rows_end - supernodes_[s].rows_begin;
    cost[s] = nc * nc * nc / 3.0 + nc * nc * nr + nc * nr * nr + (nc + nr) * (nc + nr);
    // Small fronts (the fused kernel, assembly by scalar loops) take about twice the time per
    // unit of cost of the large ones (LAPACK/BLAS), measured per task.
    if (nc * (nc + nr) < kLargeFrontBlocks) cost[s] *= 2.0;
    subtree[s] += cost[s];
    if (supernodes_[s].parent >= 0) subtree[supernodes_[s].parent] += subtree[s];
  }
  double total = 0.0;
  for (int s = 0; s < ns; ++s) total += cost[s];
  // (A heap of the candidates: a long chain of separators, as in a path-like graph, takes tens of
  // thousands of splits; generated 1M-node graph: 65k.)
  auto smaller = [&](int a, int b) { return subtree[a] != subtree[b] ? subtree[a] < subtree[b] : a > b; };
  std::vector<int> candidates, top;
  for (int s = 0; s < ns; ++s)
    if (supernodes_[s].parent < 0) candidates.push_back(s);
  std::make_heap(candidates.begin(), candidates.end(), smaller);
  while (!candidates.empty()) {
    const int split = candidates.front();
    if (subtree[split] <= kMaxTaskShare * total) break;
    if (child_start_[split] == child_start_[split + 1]) break;  // a leaf: cannot split further
    std::pop_heap(candidates.begin(), candidates.end(), smaller);
    candidates.pop_back();
    top.push_back(split);
    for (int k = child_start_[split]; k < child_start_[split + 1]; ++k) {
      candidates.push_back(children_[k]);
      std::push_heap(candidates.begin(), candidates.end(), smaller);
    }
  }
  std::sort(top.begin(), top.end());  // postorder: children before parents
  // Priorities (list scheduling by the longest path to the end): a task's cost plus that of the
  // top tasks above it, which cannot start before it is done. The chains of large separators
  // near the root are what two threads cannot share, so the subtrees below them go first.
  std::vector<double> above(ns, 0.0);  // per top supernode: its cost and its ancestors'
  for (auto it = top.rbegin(); it != top.rend(); ++it) {
    const int p = supernodes_[*it].parent;
    above[*it] = cost[*it] + (p >= 0 ? above[p] : 0.0);
  }
  auto tail = [&](int root, bool whole_subtree) {
    const int p = supernodes_[root].parent;
    return (whole_subtree ? subtree[root] : cost[root]) + (p >= 0 ? above[p] : 0.0);
  };
  std::sort(candidates.begin(), candidates.end(), [&](int a, int b) {
    const double ta = tail(a, true), tb = tail(b, true);
    return ta != tb ? ta > tb : a < b;
  });

  // Subtree ranges: a subtree's supernodes are contiguous in postorder, ending at its root.
  std::vector<int> begin(ns);
  for (int s = 0; s < ns; ++s) begin[s] = s;
  for (int s = 0; s < ns; ++s)
    if (supernodes_[s].parent >= 0) begin[supernodes_[s].parent] = std::min(begin[supernodes_[s].parent], begin[s]);
  tasks_.clear();
  num_subtree_tasks_ = static_cast<int>(candidates.size());
  std::vector<int> task_of_top(ns, -1);
  for (int root : candidates) tasks_.push_back({begin[root], root, true, -1, 0, subtree[root], tail(root, true)});
  for (int s : top) {
    task_of_top[s] = static_cast<int>(tasks_.size());
    tasks_.push_back({s, s, false, -1, 0, cost[s], tail(s, false)});
  }
  for (Task& t : tasks_) {
    const int p = supernodes_[t.root].parent;
    if (p >= 0) {
      t.parent = task_of_top[p];
      if (t.parent < 0) throw std::logic_error("BlockSymbolic: a task's parent is not a top task");
      ++tasks_[t.parent].num_children;
    }
  }
  std::vector<char> in_top(n_, 0);
  for (int s : top)
    for (int j = supernodes_[s].first; j < supernodes_[s].last; ++j) in_top[j] = 1;
  task_top_start_.assign(1, 0);
  task_top_rows_.clear();
  row_slot_.assign(rows_.size(), -1);
  std::vector<int> slot(n_, -1);
  for (int t = 0; t < num_subtree_tasks_; ++t) {
    const int first = static_cast<int>(task_top_rows_.size());
    for (int s = tasks_[t].begin; s <= tasks_[t].root; ++s)
      for (int k = supernodes_[s].rows_begin; k < supernodes_[s].rows_end; ++k) {
        const int row = rows_[k];
        if (!in_top[row]) continue;
        if (slot[row] < 0) slot[row] = static_cast<int>(task_top_rows_.size()) - first, task_top_rows_.push_back(row);
        row_slot_[k] = slot[row];
      }
    for (size_t q = first; q < task_top_rows_.size(); ++q) slot[task_top_rows_[q]] = -1;
    task_top_start_.push_back(static_cast<int>(task_top_rows_.size()));
  }

  // Estimates: one thread does everything; two cannot beat half of it nor the longest chain of
  // tasks (a subtree's work, then the top tasks above it).
  std::vector<double> chain(tasks_.size(), 0.0);
  double longest = 0.0;
  for (size_t t = 0; t < tasks_.size(); ++t) {  // children's tasks come first
    chain[t] += tasks_[t].cost;
    longest = std::max(longest, chain[t]);
    if (tasks_[t].parent >= 0) chain[tasks_[t].parent] = std::max(chain[tasks_[t].parent], chain[t]);
  }
  // (A parent's chain was raised to its children's before its own cost is added: top tasks
  // follow their children in tasks_.)
  serial_cost_ = total;
  parallel_cost_ = std::max(0.5 * total, longest);

  // Memory: the largest update, and one thread's stack: every update kept for a top task (any
  // thread may have made it) plus the largest peak inside one subtree, replaying its order.
  max_update_ = 0;
  long long kept = 0, inner = 0;
  auto packed = [](long long nr) { return nr * (nr + 1) / 2; };
  for (int s = 0; s < ns; ++s) {
    const long long nr = supernodes_[s].rows_end - supernodes_[s].rows_begin;
    max_update_ = std::max(max_update_, nr * nr);
  }
  for (const Task& t : tasks_) kept += packed(supernodes_[t.root].rows_end - supernodes_[t.root].rows_begin);
  for (int i = 0; i < num_subtree_tasks_; ++i) {
    long long current = 0, peak = 0;
    std::vector<long long> pushed;
    for (int s = tasks_[i].begin; s <= tasks_[i].root; ++s) {
      for (int c = child_start_[s]; c < child_start_[s + 1]; ++c) current -= pushed.back(), pushed.pop_back();
      const long long nr = supernodes_[s].rows_end - supernodes_[s].rows_begin;
      if (nr > 0) pushed.push_back(packed(nr)), current += packed(nr);
      peak = std::max(peak, current);
    }
    inner = std::max(inner, peak);
  }
  stack_blocks_ = kept + inner;
}

BlockCholesky::BlockCholesky(std::shared_ptr<const BlockSymbolic> symbolic) : symbolic_(std::move(symbolic)) {}

namespace {

// Freed factor buffers kept for the next factorisation, up to kPoolBytes in all. A solve's
// buffers are a few large blocks, which the C library unmaps when they are freed: the next solve
// in the same process (the mapping pipeline's re-solves, refinement, a benchmark's repeats)
// would pay its first touches again.
constexpr size_t kPoolBytes = size_t{64} << 20;

class BufferPool {
 public:
  static BufferPool& instance() {
    static BufferPool* pool = new BufferPool;  // never destroyed: buffers may be freed at exit
    return *pool;
  }
  // A block of at least `bytes`: the smallest kept one that is not more than four times larger,
  // else a new one.
  void* take(size_t bytes, size_t& capacity) {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      auto best = blocks_.end();
      for (auto it = blocks_.begin(); it != blocks_.end(); ++it)
        if (it->second >= bytes && it->second / 4 <= bytes && (best == blocks_.end() || it->second < best->second))
          best = it;
      if (best != blocks_.end()) {
        void* p = best->first;
        capacity = best->second;
        kept_ -= best->second;
        blocks_.erase(best);
        return p;
      }
    }
    void* p = std::malloc(bytes);
    if (!p) throw std::bad_alloc();
    capacity = bytes;
    return p;
  }
  void give(void* p, size_t bytes) {
    if (!p) return;
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (kept_ + bytes <= kPoolBytes) {
        blocks_.emplace_back(p, bytes);
        kept_ += bytes;
        return;
      }
    }
    std::free(p);
  }

 private:
  std::mutex mutex_;
  std::vector<std::pair<void*, size_t>> blocks_;
  size_t kept_ = 0;
};

}  // namespace

BlockCholesky::Buffer::~Buffer() { BufferPool::instance().give(data_, capacity_ * sizeof(double)); }

void BlockCholesky::Buffer::reserve(size_t n) {
  if (n <= capacity_) return;
  // Not zeroed: every use writes before it reads. Plain malloc'd memory, not transparent huge
  // pages: on a VM that hands free memory back to its host they are slower after a pause
  // (docs/benchmarks.md).
  BufferPool& pool = BufferPool::instance();
  pool.give(data_, capacity_ * sizeof(double));
  data_ = nullptr;
  capacity_ = 0;
  size_t bytes = 0;
  data_ = static_cast<double*>(pool.take(n * sizeof(double), bytes));
  capacity_ = bytes / sizeof(double);
}

void BlockCholesky::reserve(int block_size) {
  const BlockSymbolic& sym = *symbolic_;
  const long long B2 = static_cast<long long>(block_size) * block_size;
  long long panel = 0;
  for (const auto& sn : sym.supernodes()) {
    const long long nc = sn.last - sn.first, nr = sn.rows_end - sn.rows_begin;
    panel += (nc + nr) * nc * B2;
  }
  L_.reserve(static_cast<size_t>(panel));
  for (Context& c : contexts_) {
    c.update.reserve(static_cast<size_t>(sym.maxUpdateBlocks() * B2));
    c.stack.reserve(static_cast<size_t>(sym.stackBlocks() * B2));
  }
}

// The tasks of one factorisation: which are ready, how many are done.
struct BlockCholesky::Progress {
  explicit Progress(const BlockSymbolic& sym) : waiting(sym.tasks().size()), lower{&sym.tasks()} {
    for (size_t t = 0; t < waiting.size(); ++t) waiting[t] = sym.tasks()[t].num_children;
  }
  struct Lower {  // heap order: the lower priority (then the later task) below
    const std::vector<BlockSymbolic::Task>* tasks;
    bool operator()(int a, int b) const {
      const double pa = (*tasks)[a].priority, pb = (*tasks)[b].priority;
      return pa != pb ? pa < pb : a > b;
    }
  };
  std::mutex mutex;
  std::vector<int> waiting;  // per task: children not done yet
  Lower lower;
  std::vector<int> ready_top;  // top tasks whose children are done, a heap by priority
  int next_subtree = 0;
  size_t done = 0;
  bool failed = false;
};

void BlockCholesky::runTasks(int k, const BlockSystem& system) {
  const BlockSymbolic& sym = *symbolic_;
  const auto& tasks = sym.tasks();
  Progress& progress = *progress_;
  for (int spins = 0;;) {
    int t = -1;
    {
      const std::lock_guard<std::mutex> lock(progress.mutex);
      if (progress.failed || progress.done == tasks.size()) return;
      if (!progress.ready_top.empty()) {  // the one with the longest path above it
        std::pop_heap(progress.ready_top.begin(), progress.ready_top.end(), progress.lower);
        t = progress.ready_top.back();
        progress.ready_top.pop_back();
      } else if (progress.next_subtree < sym.numSubtreeTasks()) {
        t = progress.next_subtree++;
      }
    }
    if (t < 0) {  // the other thread is finishing what the next task waits for
      waitActively(spins);
      continue;
    }
    spins = 0;
    const BlockSymbolic::Task& task = tasks[t];
    // The block sizes of the stages compiled with B fixed (the inner loops over a block's rows
    // unrolled), any other at run time.
    switch (B_) {
      case 1: factorTask<1>(k, task, system); break;
      case 3: factorTask<3>(k, task, system); break;
      case 4: factorTask<4>(k, task, system); break;
      case 6: factorTask<6>(k, task, system); break;
      default: factorTask<0>(k, task, system); break;
    }
    const std::lock_guard<std::mutex> lock(progress.mutex);
    if (!contexts_[k].error.empty()) {
      progress.failed = true;
      return;
    }
    ++progress.done;
    if (task.parent >= 0 && --progress.waiting[task.parent] == 0) {
      progress.ready_top.push_back(task.parent);
      std::push_heap(progress.ready_top.begin(), progress.ready_top.end(), progress.lower);
    }
  }
}

bool BlockCholesky::factorize(const BlockSystem& system) {
  const BlockSymbolic& sym = *symbolic_;
  if (system.numBlocks() != sym.numBlocks()) throw std::invalid_argument("BlockCholesky: pattern mismatch");
  const int B = system.blockSize();
  B_ = B;
  factored_ = false;
  error_.clear();
  const auto& sns = sym.supernodes();
  const int ns = static_cast<int>(sns.size());
  offset_.assign(ns + 1, 0);
  for (int s = 0; s < ns; ++s) {
    const long long nc = sns[s].last - sns[s].first, nr = sns[s].rows_end - sns[s].rows_begin;
    offset_[s + 1] = offset_[s] + (nc + nr) * B * nc * B;
  }
  // The buffers keep their memory from one factorisation to the next, and are not zeroed on
  // growth: first touches and clearing of fresh memory cost as much as the arithmetic here.
  reserve(B);
  update_offset_.resize(ns);
  update_owner_.assign(ns, -1);
  if (consumed_size_ != ns) consumed_.reset(new std::atomic<bool>[ns]), consumed_size_ = ns;
  for (int s = 0; s < ns; ++s) consumed_[s].store(false, std::memory_order_relaxed);
  setBlasThreads(blasThreads());
  for (Context& c : contexts_) c.top = 0, c.error.clear(), c.kept.clear();

  // Two threads take the tasks as they come free; one does it all when the work is small or the
  // machine has one core. (If the helper is busy elsewhere, this thread takes every task and
  // the helper's turn finds none left.)
  Progress progress(sym);
  progress_ = &progress;
  const double flops = sym.parallelCost() * B * B * B;
  if (twoThreads() && flops >= 2e6 && sym.parallelCost() < 0.9 * sym.serialCost()) {
    const std::shared_ptr<Ticket> second = post([&] { runTasks(1, system); });
    runTasks(0, system);
    second->wait();
  } else {
    runTasks(0, system);
  }
  progress_ = nullptr;
  for (const Context& c : contexts_)
    if (!c.error.empty()) {
      error_ = c.error;
      return false;
    }
  factored_ = true;
  return true;
}

template <int kB>
void BlockCholesky::factorTask(int k, const BlockSymbolic::Task& task, const BlockSystem& system) {
  const BlockSymbolic& sym = *symbolic_;
  const int B = kB > 0 ? kB : B_;
  const auto& sns = sym.supernodes();
  Context& ctx = contexts_[k];
  const std::vector<int>& colptr = system.colPtr();
  const std::vector<double>& values = system.values();
  const std::vector<int>& bstart = system.blockStart();
  const std::vector<int>& rel = sym.relative();

  releaseConsumed(ctx);
  for (int s = task.begin; s <= task.root; ++s) {
    const auto& sn = sns[s];
    const int nc = sn.last - sn.first, nr = sn.rows_end - sn.rows_begin;
    const int m = (nc + nr) * B, w = nc * B, r = nr * B;
    double* P = L_.get() + offset_[s];
    double* U = ctx.update.get();
    for (int j = 0; j < w; ++j) std::fill(P + static_cast<size_t>(j) * m + j, P + static_cast<size_t>(j + 1) * m, 0.0);
    for (int j = 0; j < r; ++j) std::fill(U + static_cast<size_t>(j) * r + j, U + static_cast<size_t>(j + 1) * r, 0.0);
    // Matrix entries: all in the panel (their column is one of the supernode's).
    for (int e = sym.entriesStart()[s]; e < sym.entriesStart()[s + 1]; ++e) {
      const BlockSymbolic::Entry& en = sym.entries()[e];
      const int C = en.column_block;
      const int low = bstart[C + 1] - bstart[C];
      for (int b = 0; b < B; ++b) {
        const double* col = values.data() + colptr[C * B + b] + (en.slot < 0 ? low : en.slot) * B;
        if (en.slot < 0) {  // diagonal block, upper part stored: N(a, b) for a <= b -> P(b, a)
          for (int a = 0; a <= b; ++a)
            P[static_cast<size_t>(en.local_col * B + a) * m + en.local_row * B + b] += col[a];
        } else if (!en.transposed) {  // front block = S: P(a, b) = S(a, b)
          for (int a = 0; a < B; ++a) P[static_cast<size_t>(en.local_col * B + b) * m + en.local_row * B + a] += col[a];
        } else {  // front block = S^T: P(b, a) = S(a, b)
          for (int a = 0; a < B; ++a) P[static_cast<size_t>(en.local_col * B + a) * m + en.local_row * B + b] += col[a];
        }
      }
    }
    // Extend-add the children's updates. Front position q (in blocks) is panel column q when
    // q < nc, else column q - nc of U; rows likewise. Inside a subtree task the children were
    // factored just before, by this thread: their updates are on top of its stack and are
    // popped. The updates a top task reads stay where they are (on either thread's stack).
    size_t new_top = ctx.top;
    for (int ci = sym.childStart()[s]; ci < sym.childStart()[s + 1]; ++ci) {
      const int c = sym.children()[ci];
      const auto& cn = sns[c];
      const int cr = cn.rows_end - cn.rows_begin, ld = cr * B;
      const double* Uc = contexts_[update_owner_[c]].stack.get() + update_offset_[c];
      if (task.subtree) new_top = std::min(new_top, update_offset_[c]);
      const int* cr_rel = rel.data() + cn.rows_begin;
      for (int bj = 0; bj < cr; ++bj) {
        const int qj = cr_rel[bj];
        for (int b = 0; b < B; ++b) {
          const double* src = Uc + packedColumn(static_cast<size_t>(bj * B + b), ld);
          double* dst;
          int row0;  // scalar row of front position 0 in dst's numbering
          if (qj < nc)
            dst = P + static_cast<size_t>(qj * B + b) * m, row0 = 0;
          else
            dst = U + static_cast<size_t>((qj - nc) * B + b) * r, row0 = -w;
          for (int a = b; a < B; ++a) dst[row0 + qj * B + a] += src[bj * B + a];  // diagonal block: lower
          for (int bi = bj + 1; bi < cr; ++bi) {
            const int di = row0 + cr_rel[bi] * B;
            for (int a = 0; a < B; ++a) dst[di + a] += src[bi * B + a];
          }
        }
      }
    }
    ctx.top = new_top;
    if (!task.subtree) {
      // The children's updates are read: their space may be reused, by the thread that holds
      // them, once nothing live lies above them on its stack.
      for (int ci = sym.childStart()[s]; ci < sym.childStart()[s + 1]; ++ci)
        consumed_[sym.children()[ci]].store(true, std::memory_order_release);
      releaseConsumed(ctx);
    }
    const int bad = partialFactor(P, m, w, U);
    if (bad) {
      const int local = (bad - 1) / B;
      ctx.error = "the normal equations are not positive definite (unknown block " +
                  std::to_string(sym.perm()[sn.first + std::min(local, nc - 1)]) + ")";
      return;
    }
    if (r > 0) {  // push the update's lower triangle, packed
      update_offset_[s] = ctx.top;
      update_owner_[s] = k;
      double* dst = ctx.stack.get() + ctx.top;
      for (int j = 0; j < r; ++j)
        std::copy(U + static_cast<size_t>(j) * r + j, U + static_cast<size_t>(j + 1) * r, dst + packedColumn(j, r) + j);
      ctx.top += packedSize(r);
      if (s == task.root) ctx.kept.push_back(s);  // read by a top task, on either thread
    }
  }
}

void BlockCholesky::releaseConsumed(Context& ctx) {
  while (!ctx.kept.empty() && consumed_[ctx.kept.back()].load(std::memory_order_acquire)) {
    ctx.top = update_offset_[ctx.kept.back()];
    ctx.kept.pop_back();
  }
}

Eigen::MatrixXd BlockCholesky::solve(const Eigen::MatrixXd& rhs) const {
  if (!factored_) throw std::logic_error("BlockCholesky: solve without a factorisation");
  switch (B_) {  // the gathers and scatters compiled with B fixed, as in the factorisation
    case 1: return solveFor<1>(rhs);
    case 3: return solveFor<3>(rhs);
    case 4: return solveFor<4>(rhs);
    case 6: return solveFor<6>(rhs);
    default: return solveFor<0>(rhs);
  }
}

template <int kB>
Eigen::MatrixXd BlockCholesky::solveFor(const Eigen::MatrixXd& rhs) const {
  const BlockSymbolic& sym = *symbolic_;
  const int B = kB > 0 ? kB : B_;
  const int n = sym.numBlocks();
  const int cols = static_cast<int>(rhs.cols());
  const long long N = rhs.rows();
  const std::vector<int>& perm = sym.perm();
  const std::vector<int>& rows = sym.rows();
  const auto& sns = sym.supernodes();
  const auto& tasks = sym.tasks();
  const int num_subtrees = sym.numSubtreeTasks();
  Eigen::MatrixXd Y(N, cols);  // in elimination order
  for (int c = 0; c < cols; ++c) {
    const double* src = rhs.data() + c * N;
    double* dst = Y.data() + c * N;
    for (int k = 0; k < n; ++k)
      for (int a = 0; a < B; ++a) dst[static_cast<long long>(k) * B + a] = src[static_cast<long long>(perm[k]) * B + a];
  }
  size_t max_r = 0;
  for (const auto& sn : sns) max_r = std::max(max_r, static_cast<size_t>(sn.rows_end - sn.rows_begin) * B);
  const double* L = L_.get();
  const DenseKernels& kernels = denseKernels();

  // The factorisation's tasks: the subtrees on two threads, each taking the next as it comes
  // free, the top tasks on this one in between. Forward, a subtree's contributions to the top
  // tasks' rows go to a buffer of its own, added in task order afterwards; backward, the top rows
  // are solved first and only read by the subtrees. Below ~1e5 factor entries times columns one
  // thread is faster.
  const bool parallel = twoThreads() && num_subtrees >= 2 && static_cast<double>(offset_.back()) * cols >= 1e5;
  const std::vector<int>& slot_of = sym.rowSlot();
  const std::vector<int>& top_start = sym.taskTopStart();
  const std::vector<int>& top_rows = sym.taskTopRows();
  // Per subtree task t: its top rows' contributions, (count_t B) x cols from top_start[t] B cols.
  std::vector<double> contributions(static_cast<size_t>(top_rows.size()) * B * cols);
  // One supernode: forward, y_s = L11^-1 y_s and t = L21 y_s scattered into y (or, for the top
  // rows, into the subtree task's buffer); backward, t gathered from y and
  // y_s = L11^-T (y_s - L21^T t).
  auto forwardSupernode = [&](int s, double* T, double* task_rows, long long task_ld) {
    const auto& sn = sns[s];
    const int nc = sn.last - sn.first, nr = sn.rows_end - sn.rows_begin, r = nr * B;
    kernels.forwardPanel(L + offset_[s], (nc + nr) * B, nc * B, Y.data() + static_cast<long long>(sn.first) * B, N, T,
                         cols);
    for (int c = 0; c < cols; ++c) {
      double* y = Y.data() + c * N;
      double* z = task_rows ? task_rows + c * task_ld : nullptr;
      const double* src = T + c * r;
      for (int t = 0; t < nr; ++t) {
        const int k = sn.rows_begin + t;
        double* dst =
            !z || slot_of[k] < 0 ? y + static_cast<long long>(rows[k]) * B : z + static_cast<long long>(slot_of[k]) * B;
        for (int a = 0; a < B; ++a) dst[a] -= src[t * B + a];
      }
    }
  };
  auto backwardSupernode = [&](int s, double* T) {
    const auto& sn = sns[s];
    const int nc = sn.last - sn.first, nr = sn.rows_end - sn.rows_begin, r = nr * B;
    for (int c = 0; c < cols; ++c) {
      const double* y = Y.data() + c * N;
      double* dst = T + c * r;
      for (int t = 0; t < nr; ++t) {
        const double* src = y + static_cast<long long>(rows[sn.rows_begin + t]) * B;
        for (int a = 0; a < B; ++a) dst[t * B + a] = src[a];
      }
    }
    kernels.backwardPanel(L + offset_[s], (nc + nr) * B, nc * B, Y.data() + static_cast<long long>(sn.first) * B, N, T,
                          cols);
  };
  std::atomic<int> next_forward{0}, next_backward{0};
  auto forward = [&](int) {
    std::vector<double> T(max_r * cols);
    for (int t; (t = next_forward.fetch_add(1)) < num_subtrees;) {
      const long long ld = static_cast<long long>(top_start[t + 1] - top_start[t]) * B;
      double* task_rows = contributions.data() + static_cast<size_t>(top_start[t]) * B * cols;
      std::fill(task_rows, task_rows + ld * cols, 0.0);
      for (int s = tasks[t].begin; s <= tasks[t].root; ++s) forwardSupernode(s, T.data(), task_rows, ld);
    }
  };
  auto backward = [&](int) {
    std::vector<double> T(max_r * cols);
    for (int t; (t = next_backward.fetch_add(1)) < num_subtrees;)
      for (int s = tasks[t].root; s >= tasks[t].begin; --s) backwardSupernode(s, T.data());
  };
  runBoth(parallel, forward);
  for (int t = 0; t < num_subtrees; ++t) {  // the subtrees' contributions to the top rows, in order
    const long long ld = static_cast<long long>(top_start[t + 1] - top_start[t]) * B;
    const double* task_rows = contributions.data() + static_cast<size_t>(top_start[t]) * B * cols;
    for (int q = top_start[t]; q < top_start[t + 1]; ++q)
      for (int c = 0; c < cols; ++c) {
        double* dst = Y.data() + c * N + static_cast<long long>(top_rows[q]) * B;
        const double* src = task_rows + c * ld + static_cast<long long>(q - top_start[t]) * B;
        for (int a = 0; a < B; ++a) dst[a] += src[a];
      }
  }
  {  // The top tasks, one after the other (split between the threads they were no faster: the
     // solves stream the factor from memory, at ~20 GB/s here on one thread as on two).
    std::vector<double> T(max_r * cols);
    for (size_t t = num_subtrees; t < tasks.size(); ++t) forwardSupernode(tasks[t].root, T.data(), nullptr, 0);
    for (size_t t = tasks.size(); t-- > static_cast<size_t>(num_subtrees);) backwardSupernode(tasks[t].root, T.data());
  }
  runBoth(parallel, backward);
  Eigen::MatrixXd X(N, cols);
  for (int c = 0; c < cols; ++c) {
    const double* src = Y.data() + c * N;
    double* dst = X.data() + c * N;
    for (int k = 0; k < n; ++k)
      for (int a = 0; a < B; ++a) dst[static_cast<long long>(perm[k]) * B + a] = src[static_cast<long long>(k) * B + a];
  }
  return X;
}

}  // namespace barymap::backend::detail
