#pragma once
// Size limits on what a request may ask of the numerics, checked on the JSON before any
// matrix is read or any decomposition runs: a request that asks for more is refused with
// RequestError(field, "... (limit max_states)", "too_large"). The CLI and the server use the
// defaults; a caller with other needs passes its own.
#include <cstddef>

namespace fulcrum::requests {

struct Limits {
    // States of a model given as matrices (model.A is at most max_states x max_states); also
    // the most rows or columns any matrix, and the most entries any list (Q_diag, poles) of a
    // request may have. The numerics are O(n^3): 50 states design in well under a second.
    std::size_t max_states = 50;
};

}  // namespace fulcrum::requests
