#include "core/runtime/recording.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <new>
#include <stdexcept>
#include <string>

namespace fulcrum::core {

namespace {

#ifndef MADV_POPULATE_WRITE
#define MADV_POPULATE_WRITE 23  // Linux 5.14; older kernels refuse it and the pages are touched
#endif

// The buffer of a recording: an anonymous mapping, zeroed by the kernel, every page of it
// populated before the loop runs (a first-touch fault in the loop would cost a real-time
// sample its deadline). A 600 s run at 1 kHz is 62 MB: as 4 KiB pages that was 15,000 faults
// and a memset over them, about 0.3 s on the 2-core VM (more than the run itself); as
// transparent huge pages, asked for with madvise (Debian's kernels have THP "madvise" or
// "always"; "never" makes it 4 KiB pages again, nothing else changes), populated in one call,
// it is ~30 faults and no second pass. Small recordings stay ordinary pages.
double* map_zeroed(std::size_t bytes) {
    if (bytes == 0) return nullptr;
    void* p = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    constexpr std::uintptr_t kHuge = std::uintptr_t{2} << 20;
    const auto begin = (reinterpret_cast<std::uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
    const auto end = (reinterpret_cast<std::uintptr_t>(p) + bytes) & ~(kHuge - 1);
    // Advice only: refused, the recording is the same, just slower to populate.
    if (end > begin) (void)madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
    if (madvise(p, bytes, MADV_POPULATE_WRITE) != 0) {
        auto* c = static_cast<volatile char*>(p);
        for (std::size_t k = 0; k < bytes; k += 4096) c[k] = 0;
    }
    return static_cast<double*>(p);
}

}  // namespace

void Recording::Unmap::operator()(double* p) const {
    if (p) munmap(p, bytes);
}

Recording::Recording(SampleLayout layout, std::int64_t capacity_rows)
    : layout_(std::move(layout)),
      capacity_(std::max<std::int64_t>(capacity_rows, 0)),
      data_(map_zeroed(static_cast<std::size_t>(capacity_) * layout_.width() * sizeof(double)),
            Unmap{static_cast<std::size_t>(capacity_) * layout_.width() * sizeof(double)}) {}

bool Recording::append(const double* row) {
    double* slot = next_slot();
    if (!slot) return false;
    std::copy(row, row + width(), slot);
    publish();
    return true;
}

double* Recording::next_slot() {
    if (local_rows_ >= capacity_) return nullptr;
    return data_.get() + static_cast<std::size_t>(local_rows_) * width();
}

void Recording::publish() {
    ++local_rows_;
    rows_.store(local_rows_, std::memory_order_release);
}

Recording::ColumnView Recording::column(std::size_t j, std::int64_t count) const {
    if (j >= width())
        throw std::out_of_range("column " + std::to_string(j) + " of a " + std::to_string(width()) +
                                "-column recording");
    const std::int64_t n = count >= 0 ? std::min(count, rows()) : rows();
    return ColumnView(data_.get() + j, static_cast<Eigen::Index>(n),
                      Eigen::InnerStride<>(static_cast<Eigen::Index>(width())));
}

std::int64_t Recording::held_rows() const {
    if (!layout_.has_held()) return 0;
    const ColumnView h = held();
    std::int64_t n = 0;
    for (Eigen::Index k = 0; k < h.size(); ++k) n += h(k) != 0.0 ? 1 : 0;
    return n;
}

std::unique_ptr<Recording> Recording::from_rows(SampleLayout layout, const std::vector<double>& rows) {
    const std::size_t w = layout.width();
    if (w == 0 || rows.size() % w != 0)
        throw std::invalid_argument(std::to_string(rows.size()) + " values are not whole rows of " + std::to_string(w) +
                                    " columns");
    auto r = std::make_unique<Recording>(std::move(layout), static_cast<std::int64_t>(rows.size() / w));
    for (std::size_t k = 0; k < rows.size(); k += w) r->append(rows.data() + k);
    return r;
}

}  // namespace fulcrum::core
