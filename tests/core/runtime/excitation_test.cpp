// core/runtime/excitation.hpp against properties that hold independently of the code:
// a maximal-length sequence's period 2^n - 1, its balance (2^(n-1) ones) and its two-valued
// circular autocorrelation (N at lag 0, -1 at every other lag); a chirp's zero crossings
// (twice the integral of its frequency); a PRBS's clock and order for a band; the window.
#include "core/runtime/excitation.hpp"

#include <catch2/catch.hpp>
#include <cmath>

#include "core/control/errors.hpp"

namespace {

fulcrum::core::SignalShape shape_of(fulcrum::core::SignalShape::Kind k) {
    fulcrum::core::SignalShape s;
    s.kind = k;
    s.amplitude = 1.5;
    return s;
}

// Sign changes of e over [t0, t1) sampled every dt.
int zero_crossings(const fulcrum::core::Excitation& e, double t0, double t1, double dt) {
    int n = 0;
    double prev = e.value(t0 + dt / 2);
    for (double t = t0 + 1.5 * dt; t < t1; t += dt) {
        const double v = e.value(t);
        if ((v > 0) != (prev > 0)) ++n;
        prev = v;
    }
    return n;
}

}  // namespace

TEST_CASE("excitation: every register order 3..20 gives a maximal-length sequence, balanced", "[excitation]") {
    for (int n = 3; n <= 20; ++n) {
        INFO("n = " << n);
        const auto bits = fulcrum::core::Excitation::ml_sequence(n, 1);
        const std::size_t N = (1u << n) - 1u;
        REQUIRE(bits.size() == N);
        std::size_t ones = 0;
        for (auto b : bits) ones += b;
        CHECK(ones == (N + 1) / 2);  // 2^(n-1) ones and 2^(n-1) - 1 zeros: only a maximal sequence has both
        // The register's period is exactly N: the sequence does not repeat within it (the
        // first n bits, the register's state, occur once).
        std::uint32_t first = 0, state = 0;
        for (int k = 0; k < n; ++k) first |= static_cast<std::uint32_t>(bits[static_cast<std::size_t>(k)]) << k;
        int seen = 0;
        for (std::size_t k = 0; k < N; ++k) {
            state = 0;
            for (int j = 0; j < n; ++j) state |= static_cast<std::uint32_t>(bits[(k + static_cast<std::size_t>(j)) % N]) << j;
            if (state == first) ++seen;
        }
        CHECK(seen == 1);
    }
}

TEST_CASE("excitation: a PRBS's circular autocorrelation is N at lag 0 and -1 elsewhere", "[excitation]") {
    const auto bits = fulcrum::core::Excitation::ml_sequence(7, 5);
    const int N = static_cast<int>(bits.size());
    for (int lag = 0; lag < N; ++lag) {
        int r = 0;
        for (int k = 0; k < N; ++k) r += (bits[static_cast<std::size_t>(k)] ? 1 : -1) * (bits[static_cast<std::size_t>((k + lag) % N)] ? 1 : -1);
        CHECK(r == (lag == 0 ? N : -1));
    }
}

TEST_CASE("excitation: a PRBS for a band: clock 0.443 / f_high, the shortest register spanning 1 / f_low, +/- A", "[excitation]") {
    auto s = shape_of(fulcrum::core::SignalShape::Kind::prbs);
    s.f_low_hz = 0.1;
    s.f_high_hz = 10.0;
    s.offset = 0.25;
    const fulcrum::core::Excitation e(s);
    CHECK(e.prbs_clock_s() == Approx(0.0443));
    // (2^n - 1) 0.0443 s >= 10 s: n = 8 (255 clocks, 11.3 s); n = 7 gives 5.6 s.
    CHECK(e.prbs_order() == 8);
    CHECK(e.prbs_period_s() == Approx(255 * 0.0443));
    double mean = 0;
    const int samples = 255 * 443;  // one period at 0.1 ms
    for (int k = 0; k < samples; ++k) {
        const double v = e.value(k * 1e-4);
        CHECK((v == Approx(1.75) || v == Approx(-1.25)));
        mean += v;
    }
    // One more +A clock than -A in a period: the mean is offset + A / N.
    CHECK(mean / samples == Approx(0.25 + 1.5 / 255).margin(1e-3));
    // The sequence repeats with the period.
    for (double t : {0.01, 1.234, 7.77}) CHECK(e.value(t) == e.value(t + e.prbs_period_s()));
    // Another seed: another phase of the same sequence, so the same balance.
    s.seed = 77;
    const fulcrum::core::Excitation other(s);
    int differ = 0;
    for (int k = 0; k < 255; ++k) differ += other.value((k + 0.5) * e.prbs_clock_s()) != e.value((k + 0.5) * e.prbs_clock_s());
    CHECK(differ > 0);
}

TEST_CASE("excitation: a chirp crosses zero twice per cycle of its swept frequency", "[excitation]") {
    auto s = shape_of(fulcrum::core::SignalShape::Kind::chirp);
    s.f0_hz = 0.5;
    s.f1_hz = 5.0;
    s.sweep_s = 20.0;
    const fulcrum::core::Excitation lin(s);
    // Linear: cycles = (f0 + f1) / 2 * S = 55 over a sweep, 110 crossings.
    CHECK(std::abs(zero_crossings(lin, 0, 20, 1e-4) - 110) <= 2);
    // The instantaneous frequency at the sweep's middle, from the crossings over 1 s there:
    // f(10 s) = 2.75 Hz.
    CHECK(std::abs(zero_crossings(lin, 9.5, 10.5, 1e-4) - 5.5) <= 1.5);
    s.log_sweep = true;
    const fulcrum::core::Excitation lg(s);
    // Logarithmic: cycles = f0 S (k - 1) / ln k with k = 10: 0.5 * 20 * 9 / ln 10 = 39.09.
    CHECK(std::abs(zero_crossings(lg, 0, 20, 1e-4) - 2 * 39.09) <= 2);
    // It starts again after each sweep.
    CHECK(lin.value(3.3) == Approx(lin.value(23.3)).margin(1e-9));
}

TEST_CASE("excitation: square, sine and step in their window, zero outside it", "[excitation]") {
    auto s = shape_of(fulcrum::core::SignalShape::Kind::square);
    s.period_s = 2.0;
    s.t_start_s = 1.0;
    s.duration_s = 4.0;
    const fulcrum::core::Excitation sq(s);
    CHECK(sq.value(0.5) == 0.0);
    CHECK(sq.value(1.5) == 1.5);
    CHECK(sq.value(2.5) == -1.5);
    CHECK(sq.value(5.5) == 0.0);
    s.kind = fulcrum::core::SignalShape::Kind::sine;
    const fulcrum::core::Excitation si(s);
    CHECK(si.value(1.5) == Approx(1.5));
    CHECK(si.value(2.0) == Approx(0.0).margin(1e-12));
    s.kind = fulcrum::core::SignalShape::Kind::step;
    s.offset = 0.5;
    const fulcrum::core::Excitation st(s);
    CHECK(st.value(0.99) == 0.0);
    CHECK(st.value(3.0) == 2.0);
}

TEST_CASE("excitation: bad shapes name the field", "[excitation][errors]") {
    auto s = shape_of(fulcrum::core::SignalShape::Kind::prbs);
    s.f_low_hz = 20;
    s.f_high_hz = 10;
    CHECK_THROWS_AS(fulcrum::core::Excitation(s), fulcrum::core::ValueError);
    s.f_low_hz = 1e-6;  // 1e6 s at a 44 ms clock: more than 2^20 clocks
    try {
        fulcrum::core::Excitation e(s);
        FAIL("accepted");
    } catch (const fulcrum::core::Error& e) {
        CHECK(e.field() == "f_low_hz");
        CHECK_THAT(e.what(), Catch::Contains("20-stage"));
    }
    auto c = shape_of(fulcrum::core::SignalShape::Kind::chirp);
    c.f0_hz = 0;
    CHECK_THROWS_AS(fulcrum::core::Excitation(c), fulcrum::core::ValueError);
    auto q = shape_of(fulcrum::core::SignalShape::Kind::square);
    q.period_s = 0;
    CHECK_THROWS_AS(fulcrum::core::Excitation(q), fulcrum::core::ValueError);
}
