#pragma once
// Input checks shared by the core's functions. Each throws the typed error of
// core/control/errors.hpp naming `field`, so the CLI and the server can point at the bad input.
#include <Eigen/Dense>
#include <string>

namespace fulcrum::core {

// Every entry finite, else NonFiniteError("<field>", "<field>(i, j) is NaN").
void require_finite(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M);
// M is rows x cols, else DimensionError.
void require_shape(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M,
                   Eigen::Index rows, Eigen::Index cols);
// M is square and non-empty, else DimensionError.
void require_square(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M);
// |M - M'| <= tol * max(1, |M|) (Frobenius), else WeightError.
void require_symmetric(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M,
                       double tol = 1e-10);
// Symmetric with smallest eigenvalue >= -tol * max(1, |M|), else WeightError naming the eigenvalue.
void require_psd(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M);
// Symmetric with smallest eigenvalue > tol * max(1, |M|), else WeightError.
void require_pd(const std::string& field, const Eigen::Ref<const Eigen::MatrixXd>& M);
// x > 0 and finite, else ValueError.
void require_positive(const std::string& field, double x);

// (M + M') / 2, evaluated into a new matrix, so `W = symmetric_part(W)` is safe. Written in
// place, `W = 0.5 * (W + W.transpose())` reads entries it has already overwritten (Eigen's
// aliasing rule) and leaves W less symmetric than before.
Eigen::MatrixXd symmetric_part(const Eigen::Ref<const Eigen::MatrixXd>& M);

// "4x4" for error messages.
std::string shape_string(const Eigen::Ref<const Eigen::MatrixXd>& M);
// A number with 10 significant digits ("0.001", "1e-05") for error messages.
std::string format_number(double x);
// Formats a complex number as "3.14" or "-1.7 + 1.15i" for error messages.
std::string format_complex(double re, double im);

}  // namespace fulcrum::core
