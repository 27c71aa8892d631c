#include "server/route_params.hpp"

#include <charconv>
#include <sstream>

#include "db/sqlite/error.hpp"

namespace fulcrum::server {

std::int64_t id_param(const Params& p, const std::string& what) {
    const std::string& s = p.at("id");
    std::int64_t v = 0;
    for (char c : s) {
        if (c < '0' || c > '9' || s.size() > 15)
            throw HttpError{404, "no " + what + " \"" + s + "\"", "id", "not_found"};
        v = v * 10 + (c - '0');
    }
    return v;
}

std::map<std::string, std::string> query_of(const std::string& target) {
    std::map<std::string, std::string> q;
    const auto qpos = target.find('?');
    if (qpos == std::string::npos) return q;
    std::istringstream in(target.substr(qpos + 1));
    std::string kv;
    while (std::getline(in, kv, '&')) {
        const auto eq = kv.find('=');
        std::string k = kv.substr(0, eq), v = eq == std::string::npos ? "" : kv.substr(eq + 1), dk, dv;
        if (percent_decode(k, dk) && percent_decode(v, dv)) q[dk] = dv;
    }
    return q;
}

std::int64_t int_param(const std::map<std::string, std::string>& q, const std::string& key, std::int64_t fallback,
                       std::int64_t lo, std::int64_t hi) {
    const auto it = q.find(key);
    if (it == q.end()) return fallback;
    // from_chars: no exceptions, no locale, the whole text must be the number.
    long long v = 0;
    const char* first = it->second.data();
    const char* last = first + it->second.size();
    const auto [end, ec] = std::from_chars(first, last, v);
    if (ec == std::errc() && end == last && v >= lo && v <= hi) return v;
    throw HttpError{400, key + " must be a whole number in " + std::to_string(lo) + ".." + std::to_string(hi), key,
                    "value"};
}

void check_name(const std::string& name, std::size_t max_bytes) {
    if (name.size() > max_bytes)
        throw HttpError{400,
                        "name is " + std::to_string(name.size()) + " bytes; at most " + std::to_string(max_bytes) +
                            " (limit max_name_bytes)",
                        "name", "too_large"};
}

Handler store_guarded(Handler h) {
    return [h = std::move(h)](const Request& req, const Params& p) -> Response {
        try {
            return h(req, p);
        } catch (const db::Error& e) {
            if (e.transient())
                throw HttpError{
                    503,
                    std::string("the run store is busy (another process holds the database); try again: ") + e.what(),
                    "", "busy"};
            if (e.full())
                throw HttpError{507, std::string("the run store is full (disk or max_db_bytes): ") + e.what(), "",
                                "storage"};
            throw;
        }
    };
}

}  // namespace fulcrum::server
