#include "core/control/observer.hpp"

#include "core/control/analysis.hpp"
#include "core/control/checks.hpp"
#include "core/control/errors.hpp"
#include "core/control/place.hpp"
#include "core/control/riccati.hpp"

namespace fulcrum::core {

namespace {
void check_ac(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C) {
    require_square("A", A);
    require_finite("A", A);
    if (C.cols() != A.rows() || C.rows() == 0)
        throw DimensionError("C", "C is " + shape_string(C) + " but must have " + std::to_string(A.rows()) +
                                      " columns and at least one row");
    require_finite("C", C);
}

// Noise model of the dual Riccati equation: state weight G Qn G', cross term G Nn.
struct Dual {
    Eigen::MatrixXd Qw, Nw;
};
Dual dual_weights(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& G,
                  const Eigen::Ref<const Eigen::MatrixXd>& C, const Eigen::Ref<const Eigen::MatrixXd>& Qn,
                  const Eigen::Ref<const Eigen::MatrixXd>& Rn, const Eigen::Ref<const Eigen::MatrixXd>& Nn) {
    check_ac(A, C);
    const Eigen::Index n = A.rows(), p = C.rows();
    const Eigen::MatrixXd Gm = G.size() ? Eigen::MatrixXd(G) : Eigen::MatrixXd::Identity(n, n);
    if (Gm.rows() != n)
        throw DimensionError("G", "G is " + shape_string(Gm) + " but must have " + std::to_string(n) + " rows");
    require_finite("G", Gm);
    require_shape("Qn", Qn, Gm.cols(), Gm.cols());
    require_psd("Qn", Qn);
    require_shape("Rn", Rn, p, p);
    require_pd("Rn", Rn);
    Dual d;
    d.Qw = Gm * Qn * Gm.transpose();
    d.Nw = Eigen::MatrixXd::Zero(n, p);
    if (Nn.size()) {
        require_shape("Nn", Nn, Gm.cols(), p);
        require_finite("Nn", Nn);
        d.Nw = Gm * Nn;
    }
    return d;
}

// The estimator problems are the regulator problems of the dual pair (A', C'); the errors
// they raise name the regulator's fields, so translate them to the estimator's.
template <class F>
auto with_dual_names(F f) {
    try {
        return f();
    } catch (const NotStabilizableError& e) {
        throw NotDetectableError("C", std::string("(C, A) is not detectable (dual test: ") + e.what() + ")");
    } catch (const NotDetectableError& e) {
        throw NotStabilizableError("Qn", std::string("the process noise does not reach every unstable mode (dual test: ") +
                                             e.what() + ")");
    }
}
}  // namespace

ObserverResult luenberger(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& C,
                          const std::vector<std::complex<double>>& poles_wanted) {
    check_ac(A, C);
    ObserverResult r;
    try {
        r.L = place(A.transpose(), C.transpose(), poles_wanted).K.transpose();
    } catch (const NotControllableError& e) {
        throw NotControllableError("C", std::string("(C, A) is not observable (dual test: ") + e.what() + ")");
    }
    r.poles = poles(A - r.L * C);
    return r;
}

KalmanResult lqe(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& G,
                 const Eigen::Ref<const Eigen::MatrixXd>& C, const Eigen::Ref<const Eigen::MatrixXd>& Qn,
                 const Eigen::Ref<const Eigen::MatrixXd>& Rn, const Eigen::Ref<const Eigen::MatrixXd>& Nn) {
    const Dual d = dual_weights(A, G, C, Qn, Rn, Nn);
    const RiccatiResult s = with_dual_names([&] { return care(A.transpose(), C.transpose(), d.Qw, Rn, d.Nw); });
    KalmanResult r;
    r.P = s.S;
    r.L = s.K.transpose();  // (P C' + G Nn) Rn^-1
    r.poles = poles(A - r.L * C);
    return r;
}

DiscreteKalmanResult dlqe(const Eigen::Ref<const Eigen::MatrixXd>& A, const Eigen::Ref<const Eigen::MatrixXd>& G,
                          const Eigen::Ref<const Eigen::MatrixXd>& C, const Eigen::Ref<const Eigen::MatrixXd>& Qn,
                          const Eigen::Ref<const Eigen::MatrixXd>& Rn, const Eigen::Ref<const Eigen::MatrixXd>& Nn) {
    const Dual d = dual_weights(A, G, C, Qn, Rn, Nn);
    const RiccatiResult s = with_dual_names([&] { return dare(A.transpose(), C.transpose(), d.Qw, Rn, d.Nw); });
    DiscreteKalmanResult r;
    r.P_prior = s.S;
    r.L_predictor = s.K.transpose();  // (A P C' + G Nn)(C P C' + Rn)^-1
    const Eigen::MatrixXd innov = C * r.P_prior * C.transpose() + Rn;
    r.M_filter = innov.ldlt().solve(C * r.P_prior).transpose();  // P C' (C P C' + Rn)^-1
    // Joseph form: equals P - M C P for the optimal M and stays symmetric in rounding.
    const Eigen::MatrixXd IMC = Eigen::MatrixXd::Identity(A.rows(), A.rows()) - r.M_filter * C;
    r.Z_posterior = IMC * r.P_prior * IMC.transpose() + r.M_filter * Rn * r.M_filter.transpose();
    r.poles = poles(A - r.L_predictor * C);
    return r;
}

}  // namespace fulcrum::core
