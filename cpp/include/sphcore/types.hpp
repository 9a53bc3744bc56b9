// Shared Eigen aliases. NumPy arrays of shape (N, D) in C order map onto these row-major types
// without a copy; a column-major type would silently copy.
#pragma once

#include <Eigen/Core>

namespace sphcore {

/// Positions or vectors, #N by D, row-major (one point per row), D fixed at compile time. Eigen
/// rejects a row-major single column, so D = 1 uses the column-major type (the same memory layout).
template <class Scalar, int D>
using PointsMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, D, D == 1 ? Eigen::ColMajor : Eigen::RowMajor>;

template <class Scalar, int D>
using PointsRef = Eigen::Ref<const PointsMatrix<Scalar, D>>;

/// A single point in D dimensions.
template <class Scalar, int D>
using Vector = Eigen::Matrix<Scalar, D, 1>;

/// Fields, #N by F, row-major (one particle per row).
template <class Scalar>
using FieldsRef = Eigen::Ref<const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

/// Output fields, #M by F, row-major.
template <class Scalar>
using FieldsOut = Eigen::Ref<Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

/// A column of per-particle scalars, #N.
template <class Scalar>
using ColumnRef = Eigen::Ref<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>;

}  // namespace sphcore
