#include "core/control/checks.hpp"

#include <cmath>
#include <sstream>

#include "core/control/errors.hpp"

namespace fulcrum::core {

std::string shape_string(const Eigen::Ref<const Eigen::MatrixXd>& M) {
    return std::to_string(M.rows()) + "x" + std::to_string(M.cols());
}

std::string format_number(double x) {
    std::ostringstream s;
    s.precision(10);
    s << x;
    return s.str();
}

std::string format_complex(double re, double im) {
    std::ostringstream s;
    s.precision(6);
    s << re;
    if (im != 0.0) s << (im > 0 ? " + " : " - ") << std::abs(im) << "i";
    return s.str();
}

void require_finite(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M) {
    for (Eigen::Index j = 0; j < M.cols(); ++j)
        for (Eigen::Index i = 0; i < M.rows(); ++i)
            if (!std::isfinite(M(i, j)))
                throw NonFiniteError(field, field + "(" + std::to_string(i + 1) + ", " +
                                                std::to_string(j + 1) + ") is " +
                                                (std::isnan(M(i, j)) ? "NaN" : "infinite") +
                                                "; every entry must be a finite number");
}

void require_shape(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M,
                   Eigen::Index rows, Eigen::Index cols) {
    if (M.rows() != rows || M.cols() != cols)
        throw DimensionError(field, field + " is " + shape_string(M) + " but must be " +
                                        std::to_string(rows) + "x" + std::to_string(cols));
}

void require_square(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M) {
    if (M.rows() == 0 || M.rows() != M.cols())
        throw DimensionError(field, field + " is " + shape_string(M) +
                                        " but must be square and non-empty");
}

void require_symmetric(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M,
                       double tol) {
    require_square(field, M);
    const double asym = (M - M.transpose()).norm();
    if (asym > tol * std::max(1.0, M.norm())) {
        std::ostringstream s;
        s << field << " must be symmetric: |" << field << " - " << field << "'| = " << asym;
        throw WeightError(field, s.str());
    }
}

Eigen::MatrixXd symmetric_part(const Eigen::Ref<const Eigen::MatrixXd>& M) {
    Eigen::MatrixXd S = 0.5 * (M + M.transpose());  // M is not S: no aliasing
    return S;
}

namespace {
double min_eigenvalue(const Eigen::Ref<const Eigen::MatrixXd>& M) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (M + M.transpose()),
                                                      Eigen::EigenvaluesOnly);
    return es.eigenvalues().minCoeff();
}
}  // namespace

void require_psd(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M) {
    require_finite(field, M);
    require_symmetric(field, M);
    const double lmin = min_eigenvalue(M);
    if (lmin < -1e-12 * std::max(1.0, M.norm())) {
        std::ostringstream s;
        s << field << " must be positive semidefinite: it has the eigenvalue " << lmin;
        throw WeightError(field, s.str());
    }
}

void require_pd(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M) {
    require_finite(field, M);
    require_symmetric(field, M);
    const double lmin = min_eigenvalue(M);
    if (lmin <= 1e-12 * std::max(1.0, M.norm())) {
        std::ostringstream s;
        s << field << " must be positive definite: its smallest eigenvalue is " << lmin;
        throw WeightError(field, s.str());
    }
}

void require_positive(const std::string& field, double x) {
    if (!std::isfinite(x) || x <= 0.0) {
        std::ostringstream s;
        s << field << " must be a finite number > 0, got " << x;
        throw ValueError(field, s.str());
    }
}

}  // namespace fulcrum::core
