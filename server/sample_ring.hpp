#pragma once
// A bounded, lock-free, single-producer single-consumer ring of fixed-width sample rows: the
// hand-over from a control-loop thread (producer) to the run manager's writer thread
// (consumer). The producer never takes a lock or allocates: push_row() copies `cols` doubles
// into a slot and publishes it with one release store; the consumer sees rows in order with
// an acquire load. Capacity is fixed at construction (rows x cols doubles, allocated and
// touched there, so the loop never page-faults on it).
//
// Counters are 64-bit row indices that only grow: written() - consumed() rows are waiting;
// the ring is full when that equals capacity(). A full ring makes push_row() return false
// (the producer decides what to do: a fast run waits, see run_manager.cpp).
//
// Thread contract: push_row/written from the producer only; pop/consumed from the consumer
// only; written()/consumed() may be read from either side.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace fulcrum::server {

class SampleRing {
public:
    SampleRing(std::size_t capacity_rows, std::size_t cols)
        : capacity_(capacity_rows ? capacity_rows : 1), cols_(cols ? cols : 1), data_(capacity_ * cols_, 0.0) {}
    SampleRing(const SampleRing&) = delete;
    SampleRing& operator=(const SampleRing&) = delete;

    std::size_t capacity() const { return capacity_; }
    std::size_t cols() const { return cols_; }
    std::int64_t written() const { return written_.load(std::memory_order_acquire); }
    std::int64_t consumed() const { return consumed_.load(std::memory_order_acquire); }

    // Producer: copies one row of cols() doubles; false (nothing written) when full.
    bool push_row(const double* row) {
        const std::int64_t w = written_.load(std::memory_order_relaxed);
        if (w - consumed_.load(std::memory_order_acquire) >= static_cast<std::int64_t>(capacity_)) return false;
        double* slot = &data_[static_cast<std::size_t>(w % static_cast<std::int64_t>(capacity_)) * cols_];
        for (std::size_t c = 0; c < cols_; ++c) slot[c] = row[c];
        written_.store(w + 1, std::memory_order_release);
        return true;
    }

    // Consumer: appends up to max_rows waiting rows (row-major) to `out`, frees their slots,
    // and returns how many it took.
    std::size_t pop(std::vector<double>& out, std::size_t max_rows) {
        const std::int64_t r = consumed_.load(std::memory_order_relaxed);
        const std::int64_t avail = written_.load(std::memory_order_acquire) - r;
        const std::size_t n = static_cast<std::size_t>(avail) < max_rows ? static_cast<std::size_t>(avail) : max_rows;
        out.reserve(out.size() + n * cols_);
        for (std::size_t i = 0; i < n; ++i) {
            const double* slot =
                &data_[static_cast<std::size_t>((r + static_cast<std::int64_t>(i)) % static_cast<std::int64_t>(capacity_)) * cols_];
            out.insert(out.end(), slot, slot + cols_);
        }
        consumed_.store(r + static_cast<std::int64_t>(n), std::memory_order_release);
        return n;
    }

private:
    const std::size_t capacity_, cols_;
    std::vector<double> data_;
    // On their own cache lines, so the two threads do not bounce one line between them.
    alignas(64) std::atomic<std::int64_t> written_{0};
    alignas(64) std::atomic<std::int64_t> consumed_{0};
};

}  // namespace fulcrum::server
