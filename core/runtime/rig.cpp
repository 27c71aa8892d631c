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

const char* to_string(FaultOrigin origin) {
    switch (origin) {
        case FaultOrigin::none: return "none";
        case FaultOrigin::device: return "device";
        case FaultOrigin::host: return "host";
    }
    return "unknown";
}

}  // namespace fulcrum::core
