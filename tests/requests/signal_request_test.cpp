// requests/signal_request.hpp through the run spec: controller.excitation and the references'
// new shapes, read and refused naming the field.
#include "requests/signal_request.hpp"

#include <catch2/catch.hpp>

#include "requests/design.hpp"
#include "requests/run_request.hpp"

namespace {

nlohmann::json open_loop_qube(const nlohmann::json& excitation) {
    return {{"plant", "qube"}, {"duration_s", 2}, {"dt_s", 0.002}, {"x0", {0, 3.141592653589793, 0, 0}},
            {"controller", {{"K", {{0, 0, 0, 0}}}, {"excitation", excitation}}}};
}

void expect_signal_error(const nlohmann::json& excitation, const std::string& field, const std::string& words) {
    try {
        fulcrum::requests::prepare_run(open_loop_qube(excitation));
        FAIL("accepted " << excitation.dump());
    } catch (const fulcrum::requests::RequestError& e) {
        INFO(e.what());
        CHECK(e.field() == field);
        CHECK_THAT(e.what(), Catch::Contains(words));
    }
}

}  // namespace

TEST_CASE("controller.excitation: the recorded input of an open-loop run is the signal, sampled", "[excitation]") {
    const nlohmann::json chirp = {{"shape", "chirp"}, {"amplitude", 0.8}, {"f0_hz", 0.5}, {"f1_hz", 4}, {"sweep_s", 2}};
    const auto sim = fulcrum::requests::simulate(open_loop_qube(chirp));
    const auto& rec = *sim.recording;
    const Eigen::VectorXd t = rec.time(), u = rec.input(0);
    REQUIRE(t.size() == 1001);
    double worst = 0;
    for (Eigen::Index k = 0; k < t.size(); ++k) {
        // Seed 003's chirp written out here: 0.8 sin(2 pi (0.5 tau + 3.5 tau^2 / 4)).
        const double tau = std::fmod(t(k), 2.0);
        worst = std::max(worst, std::abs(u(k) - 0.8 * std::sin(2 * 3.14159265358979323846 * (0.5 * tau + 3.5 * tau * tau / 4.0))));
    }
    CHECK(worst < 1e-12);
}

TEST_CASE("controller.excitation and references: bad signals name the field", "[excitation][errors]") {
    expect_signal_error({{"shape", "prbs"}, {"band_hz", {5, 1}}}, "controller.excitation.band_hz", "0 < f_low < f_high");
    expect_signal_error({{"shape", "prbs"}, {"band_hz", {1}}}, "controller.excitation.band_hz", "[f_low, f_high]");
    expect_signal_error({{"shape", "prbs"}, {"f0_hz", 1}}, "controller.excitation.f0_hz", "does not apply to a prbs");
    expect_signal_error({{"shape", "chirp"}, {"f0_hz", 0}}, "controller.excitation.f0_hz", "> 0");
    expect_signal_error({{"shape", "chirp"}, {"sweep", "cubic"}}, "controller.excitation.sweep", "\"linear\" or \"log\"");
    expect_signal_error({{"shape", "step"}, {"amplitude", 1}}, "controller.excitation.shape", "square, sine, chirp or prbs");
    expect_signal_error({{"shape", "prbs"}, {"band_hz", {1e-7, 10}}}, "controller.excitation.band_hz", "20-stage");
    expect_signal_error({{"shape", "sine"}, {"period_s", 1}, {"colour", "red"}}, "controller.excitation.colour", "unknown field");
    // A reference takes the same shapes, and a step.
    nlohmann::json spec = open_loop_qube({{"shape", "sine"}, {"period_s", 1}});
    spec["controller"]["references"] = {{{"state", "arm"}, {"shape", "prbs"}, {"amplitude", 0.1}, {"band_hz", {0.1, 1}}}};
    CHECK_NOTHROW(fulcrum::requests::prepare_run(spec));
    spec["controller"]["references"] = {{{"state", "arm"}, {"shape", "chirp"}, {"period_s", 1}}};
    try {
        fulcrum::requests::prepare_run(spec);
        FAIL("a chirp with a period");
    } catch (const fulcrum::requests::RequestError& e) {
        CHECK(e.field() == "controller.references[0].period_s");
    }
}
