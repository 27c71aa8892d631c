#pragma once
// What a route reads from its path and query, shared by the runs and identification routes.
#include <cstdint>
#include <map>
#include <string>

#include "server/router.hpp"

namespace fulcrum::server {

// The {id} path parameter as a whole number; a 404 "no <what> \"x\"" for anything else.
std::int64_t id_param(const Params& p, const std::string& what);
// ?a=1&b=x -> {a: 1, b: x}, percent-decoded; a pair that does not decode is left out.
std::map<std::string, std::string> query_of(const std::string& target);
// q[key] as a whole number in [lo, hi], `fallback` when absent; a 400 naming the key otherwise.
std::int64_t int_param(const std::map<std::string, std::string>& q, const std::string& key, std::int64_t fallback,
                       std::int64_t lo, std::int64_t hi);

// A run's or an identification's name: a 400 naming "name" past max_bytes (limit max_name_bytes).
void check_name(const std::string& name, std::size_t max_bytes);

// `h` with the store's own faults as answers, for every route on the run store: busy (another
// process holds the file) a 503 `busy` to retry, full a 507 `storage`; any other error goes on
// (a 500 the router logs).
Handler store_guarded(Handler h);

}  // namespace fulcrum::server
