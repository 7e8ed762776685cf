#include "optim/internal/dense_cholesky.h"

#include <algorithm>
#include <cmath>

namespace tensegrity::internal {

namespace {

// Eigen's triangular solves work in panels of this many columns (EIGEN_TUNE_TRIANGULAR_PANEL_WIDTH).
constexpr Eigen::Index kPanel = 8;
// Below this size Eigen::LLT factorises column by column (llt_inplace::unblocked).
constexpr Eigen::Index kUnblockedBelow = 32;

// Σ_t a[t * stride_a] b[t] for t < k summed as Eigen 3.4's vectorised redux of a cwiseProduct on
// SSE2 (packets of two, two packet accumulators, then the two lanes, then the odd tail).
inline double ReduxSum(const double* a, const double* b, Eigen::Index k) {
  if (k < 2) return a[0] * b[0];
  const Eigen::Index size2 = (k / 4) * 4, size1 = (k / 2) * 2;
  double r0 = a[0] * b[0], r1 = a[1] * b[1];
  if (size1 > 2) {
    double s0 = a[2] * b[2], s1 = a[3] * b[3];
    for (Eigen::Index t = 4; t < size2; t += 4) {
      r0 = r0 + a[t] * b[t];
      r1 = r1 + a[t + 1] * b[t + 1];
      s0 = s0 + a[t + 2] * b[t + 2];
      s1 = s1 + a[t + 3] * b[t + 3];
    }
    r0 = r0 + s0;
    r1 = r1 + s1;
    if (size1 > size2) {
      r0 = r0 + a[size2] * b[size2];
      r1 = r1 + a[size2 + 1] * b[size2 + 1];
    }
  }
  double result = r0 + r1;
  for (Eigen::Index t = size1; t < k; ++t) result = result + a[t] * b[t];
  return result;
}

// out[t] = Σ_j a[t + j lda] x[j incx] for t < rows, each summed from zero over j in order (the
// column-major kernel's per-row order); rows in blocks of 8 held in registers, as the kernel does.
inline void ColumnSums(const double* a, Eigen::Index lda, const double* x, Eigen::Index incx,
                       Eigen::Index cols, Eigen::Index rows, double* out) {
  Eigen::Index t = 0;
  for (; t + 8 <= rows; t += 8) {
    double c[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    for (Eigen::Index j = 0; j < cols; ++j) {
      const double xj = x[j * incx];
      const double* col = a + t + j * lda;
      for (int u = 0; u < 8; ++u) c[u] = col[u] * xj + c[u];
    }
    for (int u = 0; u < 8; ++u) out[t + u] = c[u];
  }
  for (; t + 2 <= rows; t += 2) {
    double c[2] = {0, 0};
    for (Eigen::Index j = 0; j < cols; ++j) {
      const double xj = x[j * incx];
      const double* col = a + t + j * lda;
      for (int u = 0; u < 2; ++u) c[u] = col[u] * xj + c[u];
    }
    out[t] = c[0];
    out[t + 1] = c[1];
  }
  for (; t < rows; ++t) {
    double c = 0;
    for (Eigen::Index j = 0; j < cols; ++j) c = a[t + j * lda] * x[j * incx] + c;
    out[t] = c;
  }
}

}  // namespace

DenseCholesky& DenseCholesky::compute(const Eigen::MatrixXd& a) {
  factor_ = a;
  const Eigen::Index n = factor_.rows();
  if (n >= kUnblockedBelow) {
    const Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> in_place(factor_);
    info_ = in_place.info();
    return *this;
  }
  double* m = factor_.data();
  // llt_inplace<double, Lower>::unblocked, entry for entry.
  double sums[kUnblockedBelow];
  for (Eigen::Index k = 0; k < n; ++k) {
    const Eigen::Index rest = n - k - 1;
    double x = m[k + k * n];
    if (k > 0) {
      // A10.squaredNorm(): a strided row, summed left to right.
      double squared = m[k] * m[k];
      for (Eigen::Index j = 1; j < k; ++j) squared = squared + m[k + j * n] * m[k + j * n];
      x -= squared;
    }
    if (x <= 0) {
      info_ = Eigen::NumericalIssue;
      return *this;
    }
    x = std::sqrt(x);
    m[k + k * n] = x;
    double* column = m + k * n;
    if (k > 0 && rest == 1) {
      // A 1 × k by k × 1 product: Eigen takes a dot product, summed left to right.
      double dot = m[k + 1] * m[k];
      for (Eigen::Index j = 1; j < k; ++j) dot = dot + m[k + 1 + j * n] * m[k + j * n];
      column[k + 1] = column[k + 1] + (-1.0) * dot;
    } else if (k > 0 && rest > 1) {
      // A21 −= A20 A10ᵀ by the column-major kernel: per row a sum from zero over the columns in
      // order, then res + (sum · −1).
      ColumnSums(m + k + 1, n, m + k, n, k, rest, sums);
      for (Eigen::Index i = 0; i < rest; ++i) column[k + 1 + i] = sums[i] * -1.0 + column[k + 1 + i];
    }
    for (Eigen::Index i = k + 1; i < n; ++i) column[i] /= x;
  }
  info_ = Eigen::Success;
  return *this;
}

void DenseCholesky::solveInPlace(Eigen::VectorXd& b) const {
  const Eigen::Index n = factor_.rows();
  const double* m = factor_.data();
  double* r = b.data();
  // L y = b: triangular_solve_vector<OnTheLeft, Lower, ColMajor>.
  for (Eigen::Index pi = 0; pi < n; pi += kPanel) {
    const Eigen::Index width = std::min(n - pi, kPanel);
    for (Eigen::Index k = 0; k < width; ++k) {
      const Eigen::Index i = pi + k;
      if (r[i] != 0.0) {
        r[i] /= m[i + i * n];
        const double ri = r[i];
        for (Eigen::Index s = i + 1; s < pi + width; ++s) r[s] = r[s] - ri * m[s + i * n];
      }
    }
    const Eigen::Index end = pi + width;
    const Eigen::Index below = n - end;
    if (below > 0) {
      // The column-major kernel over the panel's columns (per row: from zero, columns in order,
      // then res + (sum · −1)).
      double sums[kPanel * 4];
      for (Eigen::Index row0 = end; row0 < n; row0 += kPanel * 4) {
        const Eigen::Index count = std::min(n - row0, kPanel * 4);
        ColumnSums(m + row0 + pi * n, n, r + pi, 1, width, count, sums);
        for (Eigen::Index t = 0; t < count; ++t) r[row0 + t] = sums[t] * -1.0 + r[row0 + t];
      }
    }
  }
  // Lᵀ x = y: triangular_solve_vector<OnTheLeft, Upper, RowMajor> on the transposed storage
  // (row i of Lᵀ is column i of L, contiguous).
  for (Eigen::Index pi = n; pi > 0; pi -= kPanel) {
    const Eigen::Index width = std::min(pi, kPanel);
    const Eigen::Index tail = n - pi;
    if (tail > 0) {
      // The row-major kernel: per row two lanes over pairs of columns from zero, the lanes added,
      // the odd column last, then res + (sum · −1).
      // Four rows at a time (independent chains), as the kernel interleaves its rows.
      const double* x = r + pi;
      Eigen::Index i = pi - width;
      for (; i + 4 <= pi; i += 4) {
        const double* li = m + pi + i * n;
        double c0[4] = {0, 0, 0, 0}, c1[4] = {0, 0, 0, 0};
        Eigen::Index j = 0;
        for (; j + 2 <= tail; j += 2) {
          for (int u = 0; u < 4; ++u) {
            c0[u] = li[u * n + j] * x[j] + c0[u];
            c1[u] = li[u * n + j + 1] * x[j + 1] + c1[u];
          }
        }
        double sum[4];
        for (int u = 0; u < 4; ++u) sum[u] = c0[u] + c1[u];
        for (; j < tail; ++j) {
          for (int u = 0; u < 4; ++u) sum[u] = sum[u] + li[u * n + j] * x[j];
        }
        for (int u = 0; u < 4; ++u) r[i + u] = r[i + u] + -1.0 * sum[u];
      }
      for (; i < pi; ++i) {
        const double* li = m + pi + i * n;
        double c0 = 0.0, c1 = 0.0;
        Eigen::Index j = 0;
        for (; j + 2 <= tail; j += 2) {
          c0 = li[j] * x[j] + c0;
          c1 = li[j + 1] * x[j + 1] + c1;
        }
        double sum = c0 + c1;
        for (; j < tail; ++j) sum = sum + li[j] * x[j];
        r[i] = r[i] + -1.0 * sum;
      }
    }
    for (Eigen::Index k = 0; k < width; ++k) {
      const Eigen::Index i = pi - k - 1;
      const Eigen::Index s = i + 1;
      if (k > 0) r[i] -= ReduxSum(m + s + i * n, r + s, k);
      if (r[i] != 0.0) r[i] /= m[i + i * n];
    }
  }
}

Eigen::MatrixXd DenseCholesky::solve(const Eigen::MatrixXd& b) const {
  Eigen::MatrixXd x = b;
  factor_.triangularView<Eigen::Lower>().solveInPlace(x);
  factor_.transpose().triangularView<Eigen::Upper>().solveInPlace(x);
  return x;
}

}  // namespace tensegrity::internal
