#include "core/runtime/recording.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace fulcrum::core {

namespace {

// Transparent huge pages for a recording's buffer: a 600 s run at 1 kHz is 62 MB, 15,000
// 4 KiB pages whose first-touch faults cost more than the whole simulation (about 0.3 s of
// kernel time on the 2-core VM, 22,500 faults a run); as 2 MiB pages it is ~30 faults. Asked
// for with madvise (Debian's kernels default to THP "madvise" or "always"; with "never" this
// is a no-op and the buffer is simply 4 KiB pages). Only whole 2 MiB-aligned parts of the
// allocation can be huge pages, so small recordings are left alone.
void advise_huge_pages(const void* p, std::size_t bytes) {
    constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
    if (bytes < 2 * kHuge) return;
    const auto begin = (reinterpret_cast<std::uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
    const auto end = (reinterpret_cast<std::uintptr_t>(p) + bytes) & ~(kHuge - 1);
    // Advice only: if the kernel refuses it the recording is the same, just slower to touch.
    if (end > begin) (void)madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
}

}  // namespace

Recording::Recording(SampleLayout layout, std::int64_t capacity_rows)
    : layout_(std::move(layout)), capacity_(std::max<std::int64_t>(capacity_rows, 0)) {
    const std::size_t n = static_cast<std::size_t>(capacity_) * layout_.width();
    // Allocated first (not yet touched: a large block is a fresh mapping), advised, and only
    // then value-initialized: every page is written here, before the loop runs.
    data_.reserve(n);
    advise_huge_pages(data_.data(), n * sizeof(double));
    data_.assign(n, 0.0);
}

bool Recording::append(const double* row) {
    double* slot = next_slot();
    if (!slot) return false;
    std::copy(row, row + width(), slot);
    publish();
    return true;
}

double* Recording::next_slot() {
    if (local_rows_ >= capacity_) return nullptr;
    return data_.data() + static_cast<std::size_t>(local_rows_) * width();
}

void Recording::publish() {
    ++local_rows_;
    rows_.store(local_rows_, std::memory_order_release);
}

Recording::ColumnView Recording::column(std::size_t j, std::int64_t count) const {
    if (j >= width()) throw std::out_of_range("column " + std::to_string(j) + " of a " + std::to_string(width()) +
                                              "-column recording");
    const std::int64_t n = count >= 0 ? std::min(count, rows()) : rows();
    return ColumnView(data_.data() + j, static_cast<Eigen::Index>(n),
                      Eigen::InnerStride<>(static_cast<Eigen::Index>(width())));
}

std::unique_ptr<Recording> Recording::from_rows(SampleLayout layout, const std::vector<double>& rows) {
    const std::size_t w = layout.width();
    if (w == 0 || rows.size() % w != 0)
        throw std::invalid_argument(std::to_string(rows.size()) + " values are not whole rows of " +
                                    std::to_string(w) + " columns");
    auto r = std::make_unique<Recording>(std::move(layout), static_cast<std::int64_t>(rows.size() / w));
    for (std::size_t k = 0; k < rows.size(); k += w) r->append(rows.data() + k);
    return r;
}

}  // namespace fulcrum::core
