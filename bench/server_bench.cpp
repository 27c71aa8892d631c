// The lab server under load: one 1 kHz realtime seesaw run of 60 s with 20 WebSocket clients
// attached (loopback); the same 1 kHz sleep-to-deadline loop with no server at all (what the
// machine itself allows); the WebSocket fan-out rate; the SQLite write path.
// Run: build/bench/server_bench (about two and a half minutes), or one part with
// --benchmark_filter=realtime|bare|fanout|sqlite. Reports overruns and lateness p50/p99/max,
// the hypervisor's steal time over the run (from /proc/stat), frames and samples per client.
#include <benchmark/benchmark.h>

#include <atomic>
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
#include <vector>

#include "db/run_store.hpp"
#include "server/lab.hpp"
#include "server/server.hpp"

namespace {

namespace beast = boost::beast;
namespace net = boost::asio;
using nlohmann::json;

// Steal time (ms) of all CPUs so far: time the hypervisor ran something else on our vCPUs.
double steal_ms() {
    std::ifstream in("/proc/stat");
    std::string cpu;
    double v[8] = {};
    in >> cpu;
    for (double& x : v) in >> x;
    return v[7] * 1000.0 / static_cast<double>(sysconf(_SC_CLK_TCK));
}

json lqr1_run(double duration) {
    return {{"plant", "seesaw"},
            {"duration_s", duration},
            {"x0", {-0.374, 0.212232037043, 0, 0}},
            {"controller", {{"K", {{126.099486343, -83.8043023467, 12.0913200261, -27.150934813}}}}},
            {"actuator", {{"saturation_v", 6}}},
            {"realtime", true}};
}

void BM_realtime_run_60s_20_ws_clients(benchmark::State& state) {
    const double duration = static_cast<double>(state.range(0));
    const int clients = static_cast<int>(state.range(1));
    for (auto _ : state) {
        const auto dir = std::filesystem::temp_directory_path() / "fulcrum-server-bench";
        std::filesystem::remove_all(dir);
        fulcrum::server::Config c;
        c.port = 0;
        fulcrum::server::Server server(c);
        fulcrum::server::Lab lab(server, (dir / "bench.db").string());
        server.start();
        // Start the run through the API path the dashboard uses.
        fulcrum::server::Request req{"POST", "/api/runs", {}, lqr1_run(duration).dump()};
        const auto created = json::parse(server.router().handle(req).body);
        const std::int64_t run = created.at("id");
        std::vector<std::thread> threads;
        std::atomic<long> frames{0}, samples{0};
        const double steal0 = steal_ms();
        for (int i = 0; i < clients; ++i)
            threads.emplace_back([&, port = server.port()] {
                net::io_context ioc;
                beast::websocket::stream<beast::tcp_stream> ws(ioc);
                beast::get_lowest_layer(ws).connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
                ws.handshake("127.0.0.1:" + std::to_string(port), "/ws/runs/" + std::to_string(run));
                beast::flat_buffer buf;
                for (;;) {
                    buf.consume(buf.size());
                    beast::error_code ec;
                    ws.read(buf, ec);
                    if (ec) return;
                    const json m = json::parse(beast::buffers_to_string(buf.data()));
                    if (m.at("type") == "done") return;
                    ++frames;
                    samples += static_cast<long>(m.at("t").size());
                }
            });
        for (auto& t : threads) t.join();
        const auto r = json::parse(server.router().handle({"GET", "/api/runs/" + std::to_string(run), {}, ""}).body);
        const auto& timing = r.at("timing");
        state.counters["steal_ms"] = steal_ms() - steal0;
        state.counters["sched_fifo"] = timing.at("sched_fifo").get<bool>() ? 1 : 0;
        state.counters["overruns"] = timing.at("overruns").get<double>();
        state.counters["lateness_p50_us"] = timing.at("lateness_p50_us").get<double>();
        state.counters["lateness_p99_us"] = timing.at("lateness_p99_us").get<double>();
        state.counters["lateness_max_us"] = timing.at("lateness_max_us").get<double>();
        state.counters["samples_per_client"] = static_cast<double>(samples) / clients;
        state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
        lab.stop_all();
        server.stop();
        std::filesystem::remove_all(dir);
    }
}
BENCHMARK(BM_realtime_run_60s_20_ws_clients)->Args({60, 20})->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

// The floor: a SCHED_FIFO thread that only sleeps to 1 kHz absolute deadlines, as the run
// loop does, with no simulation, server or client. Its overruns are the machine's.
void BM_bare_loop_1khz(benchmark::State& state) {
    const auto n = static_cast<std::size_t>(state.range(0)) * 1000;
    for (auto _ : state) {
        std::vector<double> lateness(n);
        long overruns = 0;
        bool fifo = false;
        const double steal0 = steal_ms();
        std::thread t([&] {
            sched_param sp{};
            sp.sched_priority = 50;
            fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
            using clock = std::chrono::steady_clock;
            const auto t0 = clock::now();
            for (std::size_t k = 0; k < n; ++k) {
                const auto deadline = t0 + std::chrono::microseconds(1000 * (k + 1));
                if (clock::now() > deadline) ++overruns;
                std::this_thread::sleep_until(deadline);
                lateness[k] = std::chrono::duration<double, std::micro>(clock::now() - deadline).count();
            }
        });
        t.join();
        std::sort(lateness.begin(), lateness.end());
        state.counters["steal_ms"] = steal_ms() - steal0;
        state.counters["sched_fifo"] = fifo ? 1 : 0;
        state.counters["overruns"] = static_cast<double>(overruns);
        state.counters["lateness_p50_us"] = lateness[n / 2];
        state.counters["lateness_p99_us"] = lateness[n * 99 / 100];
        state.counters["lateness_max_us"] = lateness.back();
    }
}
BENCHMARK(BM_bare_loop_1khz)->Arg(60)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

// Fan-out: 2,000 frames of a 20-sample batch (the size a 1 kHz run sends every 20 ms)
// broadcast to 20 clients as fast as shared_state takes them; counted when every client has
// read every frame.
void BM_websocket_fanout(benchmark::State& state) {
    const int clients = static_cast<int>(state.range(0));
    const int n_frames = 2000;
    std::string frame;
    {
        json m = {{"type", "samples"}, {"first_index", 0}};
        for (const char* c : {"t", "x_c", "theta", "x_c_dot", "theta_dot", "u", "x_c_hat", "theta_hat", "x_c_dot_hat",
                              "theta_dot_hat", "x_c_meas", "theta_meas", "mode"})
            m[c] = std::vector<double>(20, 0.123456789012);
        frame = m.dump();
    }
    for (auto _ : state) {
        fulcrum::server::Config c;
        c.port = 0;
        c.ws_queue_bytes = 64u << 20;  // measure throughput, not the drop policy
        c.ws_max_queue_bytes = c.ws_queue_bytes;
        fulcrum::server::Server server(c);
        // The product has no test route: the bench adds its own topic to broadcast on.
        server.router().add_websocket("/ws/fanout",
                                      [](const fulcrum::server::Request&, const fulcrum::server::Params&) {
                                          fulcrum::server::WebSocketRoute route;
                                          route.topic = "fanout";
                                          return route;
                                      });
        server.start();
        std::vector<std::thread> threads;
        std::atomic<int> ready{0};
        std::atomic<long> received{0};
        for (int i = 0; i < clients; ++i)
            threads.emplace_back([&, port = server.port()] {
                net::io_context ioc;
                beast::websocket::stream<beast::tcp_stream> ws(ioc);
                beast::get_lowest_layer(ws).connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
                ws.handshake("127.0.0.1:" + std::to_string(port), "/ws/fanout");
                ++ready;
                beast::flat_buffer buf;
                for (int k = 0; k < n_frames; ++k) {
                    buf.consume(buf.size());
                    beast::error_code ec;
                    ws.read(buf, ec);
                    if (ec) return;
                    ++received;
                }
            });
        while (ready < clients || server.state().count("fanout") < static_cast<std::size_t>(clients))
            std::this_thread::yield();
        const auto t0 = std::chrono::steady_clock::now();
        for (int k = 0; k < n_frames; ++k) server.state().send("fanout", frame);
        for (auto& t : threads) t.join();
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        state.SetIterationTime(s);
        state.counters["frames_per_s"] = static_cast<double>(received) / s;
        state.counters["MB_per_s"] = static_cast<double>(received) * static_cast<double>(frame.size()) / s / 1e6;
        state.counters["frame_bytes"] = static_cast<double>(frame.size());
        server.stop();
    }
}
BENCHMARK(BM_websocket_fanout)->Arg(20)->Iterations(3)->UseManualTime()->Unit(benchmark::kMillisecond);

// SQLite: append a 60 s, 13-column run at 1 kHz in the server's batch size (20 rows, one
// transaction each) and in 1,000-row batches (a fast run's), to a real file.
void BM_sqlite_append(benchmark::State& state) {
    const auto batch = static_cast<std::int64_t>(state.range(0));
    const std::int64_t rows = 60000;
    const int cols = 13;
    std::vector<double> data(static_cast<std::size_t>(batch * cols), 0.5);
    const auto dir = std::filesystem::temp_directory_path() / "fulcrum-sqlite-bench";
    for (auto _ : state) {
        std::filesystem::remove_all(dir);
        fulcrum::db::RunStore store((dir / "bench.db").string());
        json layout = json::array();
        for (int i = 0; i < cols; ++i)
            layout.push_back({{"name", "c" + std::to_string(i)}, {"unit", ""}, {"role", "state"}});
        const auto id = store.create_run("bench", "seesaw", json::object(), layout);
        const auto t0 = std::chrono::steady_clock::now();
        for (std::int64_t first = 0; first < rows; first += batch)
            store.append_samples(id, first, data.data(), batch, cols);
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        state.SetIterationTime(s);
        state.counters["rows_per_s"] = static_cast<double>(rows) / s;
        state.counters["transactions_per_s"] = static_cast<double>(rows / batch) / s;
    }
    std::filesystem::remove_all(dir);
}
BENCHMARK(BM_sqlite_append)->Arg(20)->Arg(1000)->Iterations(3)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace
