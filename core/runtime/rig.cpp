#include "core/runtime/rig.hpp"

namespace fulcrum::core {

const char* to_string(RigStatus status) {
    switch (status) {
        case RigStatus::ok: return "ok";
        case RigStatus::error: return "error";
        case RigStatus::timeout: return "timeout";
        case RigStatus::not_active: return "not_active";
    }
    return "unknown";
}

}  // namespace fulcrum::core
