#pragma once
// The lab server: one io_context run by a small thread pool, a listener on host:port,
// HTTP sessions answering through a Router, WebSocket sessions joined to a SharedState.
// Logs through fulcrum::log (core/log): one line per request, warn/error for faults.
//
//   fulcrum::server::Server s({.host = "127.0.0.1", .port = 0});
//   s.router().add("GET", "/api/runs", ...);   // before start()
//   s.start();  s.port();  ...  s.stop();
//
// Beast-free header: only server.cpp and the session files include Boost.Beast.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "server/router.hpp"
#include "server/shared_state.hpp"

namespace fulcrum::server {

struct Config {
    std::string host = "127.0.0.1";
    unsigned short port = 8080;                 // 0: an ephemeral port, see Server::port()
    std::string db_path = "./data/fulcrum.db";  // for the run store (not opened yet)
    std::string web_root;                       // "" serves no static files
    std::string token;                          // required unless host is a loopback address
    std::size_t threads = 2;
    std::size_t body_limit = 1u << 20;  // 1 MiB of request body / WebSocket message
    // Bytes of samples frames that may wait for one WebSocket client before newer ones are
    // dropped for it: 1 MiB is about 4 s of a 1 kHz run, so a slow client stays near live.
    std::size_t ws_queue_bytes = 1u << 20;
    // Bytes of frames of any kind waiting for one WebSocket client: past it the client is
    // closed (a client that sends and never reads its answers). At least ws_queue_bytes.
    std::size_t ws_max_queue_bytes = 4u << 20;

    // ---- limits (docs/api.md lists each with its default) -------------------------------
    std::size_t max_json_depth = 64;    // request bodies nested deeper: 400 before parsing on
    std::size_t max_states = 50;        // states of a model given as matrices (/api/design)
    std::size_t max_connections = 512;  // open HTTP + WebSocket connections; past it: 503, closed
    // Open connections from one client address; past it: 503, closed. A class behind one NAT
    // shares an address (a dashboard holds a few connections each).
    std::size_t max_connections_per_client = 64;
    // Seconds a connection has to send a request's whole header, idle keep-alive time
    // included: a client that trickles it (slowloris) is closed after it.
    std::size_t header_timeout_s = 5;
    std::size_t worker_threads = 2;     // the pool that answers heavy requests (design, new runs)
    std::size_t max_queued_heavy = 64;  // heavy requests waiting for it; past it: 503
    std::size_t max_name_bytes = 200;   // a run's name (POST and PATCH)
    // Runs at once (all kinds) and real-time runs at once: a real-time loop needs a core of its
    // own, and one core is left to the server and the writer. 0: the number of cores less one
    // (at least 1).
    std::size_t max_runs = 8;
    std::size_t max_realtime_runs = 0;
    std::size_t max_identify_jobs = 1;  // identifications at once (each takes both cores); past it: 429
    // Samples one identification may read from the store, all its runs together (each sample
    // costs the fit about 2 outputs x (parameters + states) x 8 bytes of Jacobian): 400 past it.
    std::int64_t max_identify_samples = 400'000;
    // RK4 substeps one sample interval of an identification's data may need (a gap in t at
    // options.max_step_s): 400 past it, before the job starts (a 1e5 s gap at 1 ms is 1e8).
    std::int64_t max_substeps_per_sample = 10'000;
    double min_realtime_dt_s = 1e-4;               // 10 kHz: a real-time run's shortest sample period
    std::int64_t max_samples_per_run = 4'000'000;  // rows a run may record (4,000 s at 1 kHz)
    // Memory for the recordings of the runs in progress (each holds its run's rows until it
    // is stored and scored); a run that would pass it is a 503.
    std::size_t max_recording_bytes = std::size_t{1} << 30;
    // Request body of POST /api/runs/import (the CSV's text in JSON): 1.5 GiB, so that a run of
    // max_samples_per_run rows as the console exports it fits (13 columns, at most 25 bytes a
    // cell: 1.3 GB). The rows it becomes count in max_recording_bytes while they are held.
    std::size_t max_import_bytes = std::size_t{3} << 29;
    // Free disk the database's file system must keep after a new run's samples: a run whose
    // samples would not fit is a 507. max_db_bytes caps the file itself (0: no cap).
    std::uint64_t disk_reserve_bytes = 64ull << 20;
    std::uint64_t max_db_bytes = 0;
    // A preallocated file beside the database (<db>.ballast) that the store deletes when the
    // disk is full, so that a run's end, a delete and its purge can still be stored; made
    // again when space returns (db::RunStore::set_space). 0: none (a delete may then fail on
    // a full disk).
    std::uint64_t store_ballast_bytes = 8ull << 20;

    // The physical rigs this server offers (fulcrum serve --rig PORT): serial ports under /dev/.
    // A run spec may name only these (server/rig_registry.hpp).
    std::vector<std::string> serial_ports;
};

class Server {
public:
    explicit Server(Config config);
    ~Server();  // stop()s
    Server(const Server&) = delete;
    Server& operator=(const Server&) = delete;

    // Binds and starts the threads. Throws std::runtime_error with a clear message when the
    // host is not loopback and no token is set, when the host is not an IP address or
    // "localhost", when ws_max_queue_bytes is under ws_queue_bytes, or when the bind fails
    // (port in use, ...).
    void start();
    // Closes the listener and every connection and joins the threads; idempotent.
    void stop();

    unsigned short port() const;  // the bound port (after start())
    const Config& config() const;
    Router& router();      // add routes before start()
    SharedState& state();  // live WebSocket sessions by topic
    std::shared_ptr<SharedState> state_ptr();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace fulcrum::server
