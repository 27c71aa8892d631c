#pragma once

namespace fulcrum::cli {

// fulcrum serve [--host 127.0.0.1] [--port 8080] [--db ./data/fulcrum.db] [--web DIR] [--token SECRET]
//               [--log-level info]
// Runs the lab server until SIGINT or SIGTERM, then stops it cleanly. Exit 0 after a clean
// stop, 2 for bad arguments or a refused start (non-loopback host without a token, port in use).
// Log lines (core/log: one per request, warnings and errors) go to stderr from --log-level
// on (error, warn, info, debug, off; default info); the address line also goes to stdout.
int serve_command(int argc, char** argv);

// Sets the global log level from the value of --log-level: 0, or prints the CLI's error
// {"error", "field": "--log-level", "kind": "value"} and returns 2. Shared with main.cpp, where
// every other command takes --log-level too (default warn).
int set_log_level(const char* value);

}  // namespace fulcrum::cli
