#include "core/control/state_space.hpp"

#include <cmath>
#include <string>

#include "core/control/checks.hpp"
#include "core/control/errors.hpp"

namespace fulcrum::core {

void check_ab(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B) {
    require_square("A", A);
    require_finite("A", A);
    if (B.rows() != A.rows() || B.cols() == 0)
        throw DimensionError("B", "B is " + shape_string(B) + " but must have " +
                                      std::to_string(A.rows()) +
                                      " rows (A is " + shape_string(A) + ") and at least one column");
    require_finite("B", B);
}

void check_abk(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& B,
               const Eigen::Ref<const Eigen::MatrixXd>& K) {
    check_ab(A, B);
    require_finite("K", K);
    if (K.rows() != B.cols() || K.cols() != A.rows())
        throw DimensionError("K", "K must be " + std::to_string(B.cols()) + "x" + std::to_string(A.rows()) +
                                      " (inputs x states, u = -K x), got " + shape_string(K));
}

StateSpace::StateSpace(Eigen::MatrixXd a, Eigen::MatrixXd b, Eigen::MatrixXd c, Eigen::MatrixXd d,
                       double ts)
    : A(std::move(a)), B(std::move(b)), C(std::move(c)), D(std::move(d)), Ts(ts) {
    check_ab(A, B);
    if (C.size() == 0) C = Eigen::MatrixXd::Identity(A.rows(), A.rows());
    if (C.cols() != A.rows())
        throw DimensionError("C", "C is " + shape_string(C) + " but must have " +
                                      std::to_string(A.rows()) + " columns (one per state)");
    require_finite("C", C);
    if (D.size() == 0) D = Eigen::MatrixXd::Zero(C.rows(), B.cols());
    require_shape("D", D, C.rows(), B.cols());
    require_finite("D", D);
    if (!std::isfinite(Ts) || Ts < 0.0)
        throw ValueError("Ts", "Ts must be 0 (continuous) or a sample time > 0 in seconds, got " +
                                   std::to_string(Ts));
}

}  // namespace fulcrum::core
