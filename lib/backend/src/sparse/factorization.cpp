// Back end (internal): the two implementations of Factorization (see factorization.hpp).
#include "factorization.hpp"

#include "block_cholesky.hpp"
#include "cholmod_factorization.hpp"
#include "threads.hpp"

#include <stdexcept>

namespace barymap::backend::detail {

std::string factorizationFailure(const std::string& what, const std::string& error) {
  return what + ": " + error +
         "; some node is not constrained, or measurements or information are of extreme magnitude";
}

Eigen::MatrixXd factorAndSolve(Factorization& factorization, const BlockSystem& system, const std::string& what) {
  if (!factorization.factorize(system)) throw std::runtime_error(factorizationFailure(what, factorization.error()));
  return factorization.solve(system.rhs());
}

namespace {

using Pairs = std::vector<std::pair<int, int>>;

struct Pattern {
  int num_blocks = 0;
  Pairs pairs;
};

// The block Cholesky. The analysis and factorizeLater's work are handed to the back end's helper
// thread, so they overlap the caller's assembly; whatever touches the factor first waits for them
// (and runs them itself if the helper has not started them).
class BlockFactorization final : public Factorization {
 public:
  BlockFactorization() = default;
  explicit BlockFactorization(const BlockFactorization& other) : pattern_(other.pattern_) {
    if (other.pending_) other.pending_->wait();
    symbolic_ = other.symbolic_;
  }
  ~BlockFactorization() override { settle(std::nothrow); }

  void analyze(int num_blocks, const Pairs& pairs, int max_block_size) override {
    settle();
    pattern_ = std::make_shared<const Pattern>(Pattern{num_blocks, pairs});
    pending_ = post([this, max_block_size] {
      symbolic_ = std::make_shared<const BlockSymbolic>(BlockSystem(1, pattern_->num_blocks, pattern_->pairs, 0));
      cholesky_ = std::make_unique<BlockCholesky>(symbolic_);
      cholesky_->reserve(max_block_size);
    });
  }

  bool factorize(const BlockSystem& system) override {
    settle();
    if (!symbolic_) analyzeNow(system);
    return cholesky().factorize(system);
  }

  void factorizeLater(int block_size, std::function<void(BlockSystem&)> assemble, std::string what) override {
    settle();
    if (!pattern_) throw std::logic_error("Factorization::factorizeLater before analyze");
    pending_ = post(
        [this, block_size, assemble = std::move(assemble), what = std::move(what)] {
          BlockSystem system(block_size, pattern_->num_blocks, pattern_->pairs, 0);
          assemble(system);
          if (!symbolic_) analyzeNow(system);
          if (!cholesky().factorize(system)) throw std::runtime_error(factorizationFailure(what, cholesky_->error()));
        },
        false);
  }

  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) override {
    settle();
    return cholesky().solve(B);
  }
  const std::string& error() const override { return cholesky_ ? cholesky_->error() : none_; }
  std::unique_ptr<Factorization> sharingAnalysis() const override {
    return std::make_unique<BlockFactorization>(*this);
  }

 private:
  // Waits for the work handed to the helper, rethrowing what it threw.
  void settle() {
    if (!pending_) return;
    const std::shared_ptr<Ticket> t = std::move(pending_);
    t->wait();
  }
  void settle(std::nothrow_t) {
    try {
      settle();
    } catch (...) {
    }
  }
  void analyzeNow(const BlockSystem& system) { symbolic_ = std::make_shared<const BlockSymbolic>(system); }
  BlockCholesky& cholesky() {
    if (!cholesky_) cholesky_ = std::make_unique<BlockCholesky>(symbolic_);
    return *cholesky_;
  }

  std::shared_ptr<const Pattern> pattern_;
  std::shared_ptr<const BlockSymbolic> symbolic_;
  std::unique_ptr<BlockCholesky> cholesky_;
  std::shared_ptr<Ticket> pending_;
  std::string none_;
};

// CHOLMOD: its analysis is of the scalar matrix, so it is made at the first factorisation of each
// block size; nothing runs in the background.
class CholmodFactorization final : public Factorization {
 public:
  void analyze(int num_blocks, const Pairs& pairs, int) override {
    pattern_ = std::make_shared<const Pattern>(Pattern{num_blocks, pairs});
  }
  bool factorize(const BlockSystem& system) override {
    if (system.blockSize() != analysed_block_size_) {
      cholmod_.analyze(system);
      analysed_block_size_ = system.blockSize();
    }
    return cholmod_.factorize(system);
  }
  void factorizeLater(int block_size, std::function<void(BlockSystem&)> assemble, std::string what) override {
    if (!pattern_) throw std::logic_error("Factorization::factorizeLater before analyze");
    BlockSystem system(block_size, pattern_->num_blocks, pattern_->pairs, 0);
    assemble(system);
    if (!factorize(system)) throw std::runtime_error(factorizationFailure(what, cholmod_.error()));
  }
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) override { return cholmod_.solve(B); }
  const std::string& error() const override { return cholmod_.error(); }
  std::unique_ptr<Factorization> sharingAnalysis() const override {
    auto copy = std::make_unique<CholmodFactorization>();
    copy->pattern_ = pattern_;
    return copy;
  }

 private:
  std::shared_ptr<const Pattern> pattern_;
  CholmodCholesky cholmod_;
  int analysed_block_size_ = 0;
};

}  // namespace

void prepareFactorizations() {
  // BLAS threads settled before any thread of ours starts, then the helper started (or woken),
  // to be waiting when the first task comes.
  setBlasThreads(blasThreads());
  startHelper();
}

std::unique_ptr<Factorization> makeFactorization(LinearSolverType type) {
  if (type == LinearSolverType::Cholmod) return std::make_unique<CholmodFactorization>();
  return std::make_unique<BlockFactorization>();
}

}  // namespace barymap::backend::detail
