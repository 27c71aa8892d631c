#pragma once
// A run's samples, recorded once: rows of SampleLayout::width() doubles, row-major, in one
// buffer allocated and touched before the first sample (a page fault or a vector that grows
// would cost a real-time loop its deadline).
//
// It is also the hand-over from the loop thread to any reader (the server's writer, the
// WebSocket fan-out): the loop is the only writer; append() copies a row into slot k and then
// publishes rows() = k + 1 with a release store, so a reader that loads rows() (acquire) may
// read rows [0, rows()) while the loop goes on. Rows are never moved or overwritten.
#include <Eigen/Dense>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/runtime/sample_layout.hpp"

namespace fulcrum::core {

class Recording {
public:
    using ColumnView = Eigen::Map<const Eigen::VectorXd, 0, Eigen::InnerStride<>>;

    // capacity_rows: the run's floor(duration / dt) + 1 samples.
    Recording(SampleLayout layout, std::int64_t capacity_rows);
    Recording(const Recording&) = delete;
    Recording& operator=(const Recording&) = delete;

    const SampleLayout& layout() const { return layout_; }
    std::int64_t capacity() const { return capacity_; }
    std::size_t width() const { return layout_.width(); }
    // Rows published so far (acquire): rows [0, rows()) are complete and never change.
    std::int64_t rows() const { return rows_.load(std::memory_order_acquire); }

    // Loop thread only. False (nothing written) when the recording is full.
    bool append(const double* row);
    // Loop thread only: a slot to pack the next row into, then publish() it. nullptr when full.
    double* next_slot();
    void publish();

    const double* row(std::int64_t k) const { return data_.get() + static_cast<std::size_t>(k) * width(); }
    const double* data() const { return data_.get(); }
    // Column j over the published rows (or the first `count` rows when count >= 0).
    ColumnView column(std::size_t j, std::int64_t count = -1) const;
    ColumnView time() const { return column(SampleLayout::time_col()); }
    ColumnView state(Eigen::Index i) const { return column(layout_.state_col(i)); }
    ColumnView input(Eigen::Index i) const { return column(layout_.input_col(i)); }
    ColumnView estimate(Eigen::Index i) const { return column(layout_.estimate_col(i)); }
    ColumnView measurement(Eigen::Index i) const { return column(layout_.measurement_col(i)); }
    ColumnView mode() const { return column(layout_.mode_col()); }
    // 1 for a row the rig did not measure, 0 for a measured one; only when layout().has_held()
    // (std::logic_error otherwise: a simulated run's rows are all measured).
    ColumnView held() const { return column(layout_.held_col()); }
    // Rows marked held among the published ones (0 without the column).
    std::int64_t held_rows() const;

    // A recording read back from stored rows (crash recovery, a run opened from the store).
    static std::unique_ptr<Recording> from_rows(SampleLayout layout, const std::vector<double>& rows);

private:
    SampleLayout layout_;
    std::int64_t capacity_;
    // An anonymous mapping, not a std::vector: the kernel hands it over zeroed, so it is
    // populated (recording.cpp) without a second pass that writes the zeros again.
    struct Unmap {
        std::size_t bytes;
        void operator()(double* p) const;
    };
    std::unique_ptr<double[], Unmap> data_;
    std::int64_t local_rows_ = 0;  // the loop's own count
    alignas(64) std::atomic<std::int64_t> rows_{0};
};

}  // namespace fulcrum::core
