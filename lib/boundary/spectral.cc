// The spectral boundary cue: intervening-contour affinity, shift-invert block Lanczos on the
// normalised Laplacian, oriented Gaussian derivatives of the eigenvectors. See spectral.h.
// Thread-safety: reentrant; every buffer is local to the call.
#include "lib/boundary/spectral.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <memory>
#include <numbers>
#include <string>
#include <utility>

#include <Eigen/Eigenvalues>
#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <fmt/format.h>

#include "lib/core/rng.h"

namespace hs {

// Internal, but named: SpectralWorkspace::Buffers (external linkage) holds these types.
namespace spectral_internal {

using SparseMatrixD = Eigen::SparseMatrix<double>;

// Edge values this far outside [0, 1] (resampling rounding) are accepted, and clamped.
constexpr float kEdgeSlack = 1e-5f;
// Degrees below this fraction of the largest degree are raised to it (see spectral.h).
constexpr double kDegreeFloor = 1e-12;
// Eigenvalues below this are taken as this in the sPb weights 1 / sqrt(lambda).
constexpr double kMinWeightEigenvalue = 1e-12;
// A block column whose norm after orthogonalisation is below this fraction of its norm before
// is linearly dependent on the basis (what is left is rounding), and is replaced.
constexpr double kDependentFraction = 1e-13;
// The exact Ritz residuals are computed once their cheap upper bound is within this factor of
// the tolerance (the bound runs ~10x high on image graphs).
constexpr double kExactResidualGate = 1e4;
// Rows of the basis rotated together at a thick restart.
constexpr int kRestartRows = 256;
// Grid regions of at most this many nodes are not dissected further.
constexpr int kDissectionLeafNodes = 16;

// ---------------------------------------------------------------------------------------------
// Affinity.

// One offset (dx, dy) of the half plane dy > 0 or (dy == 0, dx > 0), with the pixels its segment
// touches as linear-index offsets from the segment's start, for a grid of a given width.
struct SegmentOffset {
  int dx = 0;
  int dy = 0;
  std::vector<int> crossed;
};

// Whether the segment from (0, 0) to (dx, dy) touches the closed unit square of pixel (px, py).
// Everything is doubled so that the square's sides are at odd integers: exact arithmetic.
bool SegmentTouchesPixel(int dx, int dy, int px, int py) {
  const int64_t x_lo = 2 * px - 1, x_hi = 2 * px + 1, y_lo = 2 * py - 1, y_hi = 2 * py + 1;
  if (std::min(0, 2 * dx) > x_hi || std::max(0, 2 * dx) < x_lo) return false;
  if (std::min(0, 2 * dy) > y_hi || std::max(0, 2 * dy) < y_lo) return false;
  // The square is disjoint from the segment's line iff all four corners lie strictly on one side.
  int positive = 0, negative = 0;
  for (const int64_t x : {x_lo, x_hi}) {
    for (const int64_t y : {y_lo, y_hi}) {
      const int64_t side = static_cast<int64_t>(dx) * y - static_cast<int64_t>(dy) * x;
      positive += side > 0;
      negative += side < 0;
    }
  }
  return positive < 4 && negative < 4;
}

std::vector<SegmentOffset> HalfPlaneOffsets(double radius, int width) {
  const int reach = static_cast<int>(std::floor(radius));
  std::vector<SegmentOffset> offsets;
  for (int dy = 0; dy <= reach; ++dy) {
    for (int dx = -reach; dx <= reach; ++dx) {
      if (dy == 0 && dx <= 0) continue;
      if (static_cast<double>(dx * dx + dy * dy) > radius * radius) continue;
      SegmentOffset o;
      o.dx = dx;
      o.dy = dy;
      for (int py = std::min(0, dy); py <= std::max(0, dy); ++py) {
        for (int px = std::min(0, dx); px <= std::max(0, dx); ++px) {
          if (SegmentTouchesPixel(dx, dy, px, py)) o.crossed.push_back(py * width + px);
        }
      }
      offsets.push_back(std::move(o));
    }
  }
  return offsets;
}

Status CheckEdgeStrength(const cv::Mat& edge_strength) {
  if (edge_strength.empty()) return Status::InvalidArgument("edge_strength: empty image");
  if (edge_strength.type() != CV_32FC1) {
    return Status::InvalidArgument(fmt::format("edge_strength: type {}, want CV_32FC1",
                                               edge_strength.type()));
  }
  for (int y = 0; y < edge_strength.rows; ++y) {
    const float* row = edge_strength.ptr<float>(y);
    for (int x = 0; x < edge_strength.cols; ++x) {
      // Written so that NaN fails too.
      if (!(row[x] >= -kEdgeSlack && row[x] <= 1.0f + kEdgeSlack)) {
        return Status::InvalidArgument(fmt::format(
            "edge_strength: value {} at (x {}, y {}) is not in [0, 1]", row[x], x, y));
      }
    }
  }
  return Status::OK();
}

// Scratch of the affinity build, kept by a workspace.
struct AffinityScratch {
  std::vector<float> edges;    // the edge map, contiguous
  std::vector<double> values;  // W per pixel and half-plane offset
};

// The affinity of a checked image with checked options, into `w` (its storage reused).
void BuildAffinity(const cv::Mat& edge_strength, const AffinityOptions& options,
                   AffinityScratch* scratch, SparseMatrixD* w) {
  const int width = edge_strength.cols, height = edge_strength.rows;
  const int n = width * height;
  const std::vector<SegmentOffset> half = HalfPlaneOffsets(options.radius, width);
  const int num_half = static_cast<int>(half.size());

  // A contiguous copy, so that the crossed-pixel offsets are plain index offsets.
  std::vector<float>& e = scratch->edges;
  e.resize(static_cast<size_t>(n));
  for (int y = 0; y < height; ++y) {
    std::memcpy(e.data() + static_cast<size_t>(y) * width, edge_strength.ptr<float>(y),
                sizeof(float) * width);
  }

  // value[p * num_half + o]: W between p and p + offset o (when that pixel exists).
  const double rho = options.rho;
  std::vector<double>& value = scratch->values;
  value.assign(static_cast<size_t>(n) * num_half, 0.0);
  for (int o = 0; o < num_half; ++o) {
    const SegmentOffset& s = half[o];
    const int x_begin = std::max(0, -s.dx), x_end = std::min(width, width - s.dx);
    for (int y = 0; y + s.dy < height; ++y) {
      for (int x = x_begin; x < x_end; ++x) {
        const int p = y * width + x;
        float m = 0.0f;
        for (const int c : s.crossed) m = std::max(m, e[p + c]);
        m = std::min(m, 1.0f);
        value[static_cast<size_t>(p) * num_half + o] = std::exp(-static_cast<double>(m) / rho);
      }
    }
  }

  // Every offset of the full disc, in increasing linear-index order (so that each column's rows
  // come out sorted): the mirrored half first, then the half itself.
  struct FullOffset {
    int dx, dy, half_index;
    bool mirrored;
  };
  std::vector<FullOffset> full;
  for (int o = 0; o < num_half; ++o) full.push_back({-half[o].dx, -half[o].dy, o, true});
  for (int o = 0; o < num_half; ++o) full.push_back({half[o].dx, half[o].dy, o, false});
  std::sort(full.begin(), full.end(), [](const FullOffset& a, const FullOffset& b) {
    return a.dy != b.dy ? a.dy < b.dy : a.dx < b.dx;
  });

  // Two passes over the same loops: the column sizes, then the entries.
  const auto for_each_entry = [&](auto&& visit) {
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        const int j = y * width + x;
        for (const FullOffset& f : full) {
          const int xi = x + f.dx, yi = y + f.dy;
          if (xi < 0 || xi >= width || yi < 0 || yi >= height) continue;
          const int i = yi * width + xi;
          // The pair's value is stored at its half-plane start: i for a mirrored offset.
          const int start = f.mirrored ? i : j;
          visit(j, i, value[static_cast<size_t>(start) * num_half + f.half_index]);
        }
      }
    }
  };
  w->resize(n, n);
  int* starts = w->outerIndexPtr();
  std::fill(starts, starts + n + 1, 0);
  for_each_entry([&](int j, int, double) { ++starts[j + 1]; });
  for (int j = 0; j < n; ++j) starts[j + 1] += starts[j];
  w->resizeNonZeros(starts[n]);
  int* rows = w->innerIndexPtr();
  double* vals = w->valuePtr();
  int p = 0;
  for_each_entry([&](int, int i, double v) {
    rows[p] = i;
    vals[p++] = v;
  });
}

// ---------------------------------------------------------------------------------------------
// Nested dissection.

void Dissect(int width, int separator, int x0, int x1, int y0, int y1, std::vector<int>* order) {
  const int w = x1 - x0, h = y1 - y0;
  if (w <= 0 || h <= 0) return;
  const bool split_x = w >= h;
  const int side = split_x ? w : h;
  if (w * h <= kDissectionLeafNodes || side < separator + 2) {
    for (int y = y0; y < y1; ++y) {
      for (int x = x0; x < x1; ++x) order->push_back(y * width + x);
    }
    return;
  }
  if (split_x) {
    const int c = x0 + (w - separator) / 2;
    Dissect(width, separator, x0, c, y0, y1, order);
    Dissect(width, separator, c + separator, x1, y0, y1, order);
    for (int y = y0; y < y1; ++y) {
      for (int x = c; x < c + separator; ++x) order->push_back(y * width + x);
    }
  } else {
    const int c = y0 + (h - separator) / 2;
    Dissect(width, separator, x0, x1, y0, c, order);
    Dissect(width, separator, x0, x1, c + separator, y1, order);
    for (int y = c; y < c + separator; ++y) {
      for (int x = x0; x < x1; ++x) order->push_back(y * width + x);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// The shift-inverted operator.

// L_sym + shift * I in the elimination order ("new" indices), its Cholesky factor copied into
// plain arrays for the block solve, and what maps back to the caller's node order.
struct ShiftedLaplacian {
  int n = 0;
  double shift = 0.0;
  std::vector<int> old_of_new;
  std::vector<int> new_of_old;
  Eigen::VectorXd inv_sqrt_degree;  // caller's order: 1 / sqrt(floored degree)
  std::vector<char> floored;        // caller's order: the degree was raised to the floor
  // Nodes without any edge (new order, by increasing caller index): L_sym's rows and columns
  // there are those of I, so each is an eigenvector of its own with eigenvalue 1, and every
  // other eigenvector is exactly 0 there. The Krylov vectors are kept exactly 0 there too.
  std::vector<int> isolated;
  SparseMatrixD upper;              // new order, upper triangle with the diagonal
  // Exact null vectors of L_sym (new order, orthonormal): D^1/2 1_C / ||D^1/2 1_C|| for each
  // connected component C none of whose degrees was floored, by increasing first node.
  Eigen::MatrixXd null_vectors;
  // Factor L (new order), its strictly-lower part stored as runs of consecutive rows (a nested
  // dissection factor is made of dense separator blocks: runs average ~10 rows), which cuts
  // the index traffic of the memory-bound solves: column j's runs are
  // [l_column_runs[j], l_column_runs[j + 1]), run r covers rows l_run_row[r] ..
  // l_run_row[r] + l_run_length[r] - 1, and the values follow in l_vals, column after column.
  // l_inv_diag[j] = 1 / L_jj.
  std::vector<int> l_column_runs;
  std::vector<int> l_run_row;
  std::vector<int> l_run_length;
  std::vector<double> l_vals;
  std::vector<double> l_inv_diag;
  // Scratch of the build.
  Eigen::VectorXd degree;
  Eigen::VectorXd self_loop;
};

int FindRoot(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

// The exact null vectors (see ShiftedLaplacian::null_vectors) of the first `max_columns`
// components of `w`'s positive off-diagonal entries that have them. (D - W) 1_C = 0 holds
// exactly on a component whose degrees are the true ones, so these need no iteration; taking
// them out of the Krylov space keeps their huge shift-inverted eigenvalue 1 / shift from
// swamping the rest in rounding.
Eigen::MatrixXd NullVectors(const SparseMatrixD& w, const ShiftedLaplacian& op, int max_columns) {
  const int n = op.n;
  std::vector<int> parent(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) parent[i] = i;
  for (int j = 0; j < n; ++j) {
    for (SparseMatrixD::InnerIterator it(w, j); it; ++it) {
      if (it.index() == j || !(it.value() > 0.0)) continue;
      const int a = FindRoot(parent, static_cast<int>(it.index())), b = FindRoot(parent, j);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  // Components numbered by first node; those with a floored degree are not null.
  std::vector<int> component(static_cast<size_t>(n), -1);
  std::vector<int> root_component(static_cast<size_t>(n), -1);
  std::vector<char> exact;
  for (int i = 0; i < n; ++i) {
    const int root = FindRoot(parent, i);
    if (root_component[root] < 0) {
      root_component[root] = static_cast<int>(exact.size());
      exact.push_back(1);
    }
    component[i] = root_component[root];
    if (op.floored[i]) exact[component[i]] = 0;
  }
  std::vector<int> column(exact.size(), -1);
  int columns = 0;
  for (size_t c = 0; c < exact.size(); ++c) {
    if (exact[c] && columns < max_columns) column[c] = columns++;
  }
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(n, columns);
  for (int i = 0; i < n; ++i) {
    const int c = column[component[i]];
    if (c >= 0) out(op.new_of_old[i], c) = 1.0 / op.inv_sqrt_degree[i];
  }
  for (int c = 0; c < columns; ++c) out.col(c).normalize();
  return out;
}

// Builds op from `w` (checked: square, symmetric, >= 0), with at most `max_null_vectors` null
// vectors (the first components). `order` is the elimination order (old index eliminated
// k-th), or empty for the identity.
void BuildShiftedLaplacian(const SparseMatrixD& w, std::span<const int> order, double shift,
                           int max_null_vectors, ShiftedLaplacian* op) {
  const int n = static_cast<int>(w.rows());
  op->n = n;
  op->shift = shift;
  op->old_of_new.resize(static_cast<size_t>(n));
  op->new_of_old.resize(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) op->old_of_new[k] = order.empty() ? k : order[k];
  for (int k = 0; k < n; ++k) op->new_of_old[op->old_of_new[k]] = k;

  Eigen::VectorXd& degree = op->degree;
  Eigen::VectorXd& self_loop = op->self_loop;
  degree.setZero(n);
  self_loop.setZero(n);
  for (int j = 0; j < n; ++j) {
    for (SparseMatrixD::InnerIterator it(w, j); it; ++it) {
      degree[j] += it.value();
      if (it.index() == j) self_loop[j] += it.value();
    }
  }
  const double max_degree = n > 0 ? degree.maxCoeff() : 0.0;
  const double floor = max_degree > 0.0 ? kDegreeFloor * max_degree : 1.0;
  op->inv_sqrt_degree.resize(n);
  op->floored.assign(static_cast<size_t>(n), 0);
  for (int i = 0; i < n; ++i) {
    op->floored[i] = degree[i] < floor;
    op->inv_sqrt_degree[i] = 1.0 / std::sqrt(std::max(degree[i], floor));
  }
  op->isolated.clear();
  for (int i = 0; i < n; ++i) {
    if (degree[i] == 0.0) op->isolated.push_back(op->new_of_old[i]);
  }
  op->null_vectors = NullVectors(w, *op, max_null_vectors);

  // Column c of the upper triangle holds, from old column j = old_of_new[c], the entries whose new
  // row is below c, then the diagonal.
  std::vector<int> starts(static_cast<size_t>(n) + 1, 0);
  for (int c = 0; c < n; ++c) {
    const int j = op->old_of_new[c];
    int count = 1;
    for (SparseMatrixD::InnerIterator it(w, j); it; ++it) {
      count += op->new_of_old[it.index()] < c;
    }
    starts[c + 1] = starts[c] + count;
  }
  SparseMatrixD& u = op->upper;
  u.resize(n, n);
  u.resizeNonZeros(starts[n]);
  std::copy(starts.begin(), starts.end(), u.outerIndexPtr());
  int* rows = u.innerIndexPtr();
  double* vals = u.valuePtr();
  std::vector<std::pair<int, double>> column;
  for (int c = 0; c < n; ++c) {
    const int j = op->old_of_new[c];
    column.clear();
    for (SparseMatrixD::InnerIterator it(w, j); it; ++it) {
      const int r = op->new_of_old[it.index()];
      if (r < c) {
        column.emplace_back(
            r, -it.value() * op->inv_sqrt_degree[it.index()] * op->inv_sqrt_degree[j]);
      }
    }
    std::sort(column.begin(), column.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    int p = starts[c];
    for (const auto& [r, v] : column) {
      rows[p] = r;
      vals[p++] = v;
    }
    rows[p] = c;
    vals[p] = 1.0 + shift - self_loop[j] * op->inv_sqrt_degree[j] * op->inv_sqrt_degree[j];
  }
}

// Upper + natural order: Eigen reads the matrix in place (no ordering, no copy).
using Cholesky = Eigen::SimplicialLLT<SparseMatrixD, Eigen::Upper, Eigen::NaturalOrdering<int>>;

// Factors op->upper with `llt`, whose symbolic analysis is redone unless *analyzed says it
// holds that of op->upper's pattern already, and copies the factor into op's runs.
Status FactorShiftedLaplacian(ShiftedLaplacian* op, Cholesky* llt_in, bool* analyzed) {
  Cholesky& llt = *llt_in;
  if (!*analyzed) {
    llt.analyzePattern(op->upper);
    *analyzed = true;
  }
  llt.factorize(op->upper);
  if (llt.info() != Eigen::Success) {
    return Status::Internal(
        "eigen solver: Cholesky factorisation of L_sym + shift * I failed (not positive "
        "definite; is shift too small for the rounding of this graph?)");
  }
  const SparseMatrixD& l = llt.matrixL().nestedExpression();
  const int n = op->n;
  op->l_column_runs.assign(static_cast<size_t>(n) + 1, 0);
  op->l_run_row.clear();
  op->l_run_length.clear();
  op->l_vals.clear();
  op->l_vals.reserve(static_cast<size_t>(l.nonZeros()));
  op->l_inv_diag.assign(static_cast<size_t>(n), 0.0);
  for (int j = 0; j < n; ++j) {
    double diag = 0.0;
    int last_row = -2;
    for (SparseMatrixD::InnerIterator it(l, j); it; ++it) {
      const int row = static_cast<int>(it.index());
      if (row == j) {
        diag = it.value();
      } else if (row > j) {
        if (row == last_row + 1) {
          ++op->l_run_length.back();
        } else {
          op->l_run_row.push_back(row);
          op->l_run_length.push_back(1);
        }
        last_row = row;
        op->l_vals.push_back(it.value());
      }
    }
    if (!(diag > 0.0) || !std::isfinite(diag)) {
      return Status::Internal(fmt::format(
          "eigen solver: Cholesky factor has a non-positive pivot {} at column {}", diag, j));
    }
    op->l_inv_diag[j] = 1.0 / diag;
    op->l_column_runs[j + 1] = static_cast<int>(op->l_run_row.size());
  }
  return Status::OK();
}

// x <- (L L^T)^-1 x for the n x b row-major block x; B = b when fixed at compile time, else 0.
template <int B>
void SolveBlockImpl(const ShiftedLaplacian& op, double* x, int runtime_b) {
  const int b = B > 0 ? B : runtime_b;
  const int n = op.n;
  const int* column_runs = op.l_column_runs.data();
  const int* run_row = op.l_run_row.data();
  const int* run_length = op.l_run_length.data();
  const double* vals = op.l_vals.data();
  constexpr int kSlots = B > 0 ? B : 16;
  const double* v = vals;
  for (int j = 0; j < n; ++j) {
    double* xj = x + static_cast<size_t>(j) * b;
    double t[kSlots];
    for (int c = 0; c < b; ++c) t[c] = xj[c] * op.l_inv_diag[j];
    for (int c = 0; c < b; ++c) xj[c] = t[c];
    for (int r = column_runs[j]; r < column_runs[j + 1]; ++r) {
      double* xi = x + static_cast<size_t>(run_row[r]) * b;
      const int length = run_length[r];
      for (int q = 0; q < length; ++q) {
        for (int c = 0; c < b; ++c) xi[q * b + c] -= v[q] * t[c];
      }
      v += length;
    }
  }
  for (int j = n - 1; j >= 0; --j) {
    double* xj = x + static_cast<size_t>(j) * b;
    double s[kSlots];
    for (int c = 0; c < b; ++c) s[c] = xj[c];
    // Column j's values end where column j + 1's begin; walk its runs backwards from there.
    for (int r = column_runs[j + 1] - 1; r >= column_runs[j]; --r) {
      const int length = run_length[r];
      v -= length;
      const double* xi = x + static_cast<size_t>(run_row[r]) * b;
      for (int q = length - 1; q >= 0; --q) {
        for (int c = 0; c < b; ++c) s[c] -= v[q] * xi[q * b + c];
      }
    }
    for (int c = 0; c < b; ++c) xj[c] = s[c] * op.l_inv_diag[j];
  }
}

void SolveBlock(const ShiftedLaplacian& op, double* x, int b) {
  switch (b) {
    case 1: SolveBlockImpl<1>(op, x, b); break;
    case 2: SolveBlockImpl<2>(op, x, b); break;
    case 4: SolveBlockImpl<4>(op, x, b); break;
    case 8: SolveBlockImpl<8>(op, x, b); break;
    default: SolveBlockImpl<0>(op, x, b); break;
  }
}

// ---------------------------------------------------------------------------------------------
// Block Krylov-Schur.

// c = v[:, from:dim]^T z, then z -= v[:, from:dim] c. Column by column, so that each basis
// vector is streamed once per product and the skinny block stays in cache (a general matrix
// product would first copy the whole basis into its packed layout).
Eigen::MatrixXd ProjectOut(const Eigen::MatrixXd& v, int from, int dim, Eigen::MatrixXd& z) {
  const int b = static_cast<int>(z.cols());
  Eigen::MatrixXd c(dim - from, b);
  for (int j = from; j < dim; ++j) {
    for (int k = 0; k < b; ++k) c(j - from, k) = v.col(j).dot(z.col(k));
  }
  for (int j = from; j < dim; ++j) {
    for (int k = 0; k < b; ++k) z.col(k) -= c(j - from, k) * v.col(j);
  }
  return c;
}

// Orthonormalises the n x b block z against the `locked` vectors, basis columns [0, dim) of v
// and within itself, writing the result to v's columns [dim, dim + b). coeff (dim x b) and r
// (b x b, upper triangular) receive the coefficients: z_in = v[:, :dim] coeff + q r, up to the
// components along the locked vectors, which are zero in exact arithmetic and dropped. In exact
// arithmetic z_in has components only along columns [coupled_from, dim) (the block tridiagonal
// structure, or everything right after a restart); the first Gram-Schmidt pass removes those,
// and full passes against everything follow, one always, another when a pass removed more than
// half of a column, so that rounding-level components along every vector are removed as in
// CGS2. A column that is dependent (rounding is all that is left of it) gets a zero diagonal in
// r and is replaced by a random vector orthogonal to everything and 0 on `zero_rows`. False
// when no such vector exists.
bool OrthonormaliseBlock(Eigen::MatrixXd& z, Eigen::MatrixXd& v, int dim, int coupled_from,
                         const Eigen::MatrixXd& locked, const std::vector<int>& zero_rows,
                         Rng& rng, Eigen::MatrixXd* coeff, Eigen::MatrixXd* r) {
  const int n = static_cast<int>(z.rows());
  const int b = static_cast<int>(z.cols());
  const int num_locked = static_cast<int>(locked.cols());
  coeff->setZero(dim, b);
  r->setZero(b, b);
  const Eigen::VectorXd norm_in = z.colwise().norm().transpose();

  if (dim > 0 || num_locked > 0) {
    Eigen::VectorXd before = norm_in;
    for (int pass = 0; pass < 3; ++pass) {
      if (pass == 0) {
        if (coupled_from < dim) {
          coeff->middleRows(coupled_from, dim - coupled_from) +=
              ProjectOut(v, coupled_from, dim, z);
        }
      } else {
        if (num_locked > 0) ProjectOut(locked, 0, num_locked, z);
        if (dim > 0) *coeff += ProjectOut(v, 0, dim, z);
      }
      const Eigen::VectorXd after = z.colwise().norm().transpose();
      if (pass >= 1) {
        bool again = false;
        for (int k = 0; k < b; ++k) again |= after[k] < 0.5 * before[k];
        if (!again) break;
      }
      before = after;
    }
  }

  for (int k = 0; k < b; ++k) {
    auto col = z.col(k);
    for (int pass = 0; pass < 2; ++pass) {
      for (int i = 0; i < k; ++i) {
        const double s = z.col(i).dot(col);
        col -= s * z.col(i);
        (*r)(i, k) += s;
      }
    }
    const double norm = col.norm();
    if (norm > kDependentFraction * norm_in[k] && norm > 0.0) {
      (*r)(k, k) = norm;
      col /= norm;
      continue;
    }
    // Dependent: a fresh direction, orthogonal to everything so far.
    if (num_locked + dim + k + static_cast<int>(zero_rows.size()) >= n) return false;
    for (int i = 0; i < n; ++i) col[i] = rng.Normal();
    for (const int i : zero_rows) col[i] = 0.0;
    for (int pass = 0; pass < 2; ++pass) {
      if (num_locked > 0) col -= locked * (locked.transpose() * col);
      if (dim > 0) col -= v.leftCols(dim) * (v.leftCols(dim).transpose() * col);
      for (int i = 0; i < k; ++i) col -= z.col(i).dot(col) * z.col(i);
    }
    const double fresh = col.norm();
    if (!(fresh > 0.0)) return false;
    col /= fresh;
  }
  v.middleCols(dim, b) = z;
  return true;
}

struct RitzPairs {
  Eigen::MatrixXd vectors;  // n x count, new order, unit columns
  Eigen::VectorXd values;   // Rayleigh quotients of L_sym
  std::vector<double> residuals;
};

// Normalises the columns of pairs->vectors and sets their Rayleigh quotients and residuals
// ||L_sym u - mu u||. `lu` is scratch.
void EvaluatePairs(const ShiftedLaplacian& op, RitzPairs* pairs, Eigen::MatrixXd* lu) {
  Eigen::MatrixXd& u = pairs->vectors;
  for (int k = 0; k < u.cols(); ++k) u.col(k).normalize();
  lu->noalias() = op.upper.selfadjointView<Eigen::Upper>() * u;
  *lu -= op.shift * u;
  pairs->values.resize(u.cols());
  pairs->residuals.resize(static_cast<size_t>(u.cols()));
  for (int k = 0; k < u.cols(); ++k) {
    const double mu = u.col(k).dot(lu->col(k));
    pairs->values[k] = mu;
    pairs->residuals[static_cast<size_t>(k)] = (lu->col(k) - mu * u.col(k)).norm();
  }
}

RitzPairs EvaluatePairs(const ShiftedLaplacian& op, Eigen::MatrixXd u) {
  RitzPairs out;
  out.vectors = std::move(u);
  Eigen::MatrixXd lu;
  EvaluatePairs(op, &out, &lu);
  return out;
}

// What the solver keeps between calls: the operator, the factorisation (with its symbolic
// analysis) and the iteration's buffers, so that a call on a graph of the same pattern
// allocates (and first-touches) almost nothing.
struct SolverWorkspace {
  ShiftedLaplacian op;
  Cholesky llt;
  bool analyzed = false;  // llt holds the symbolic analysis of op.upper's pattern
  Eigen::MatrixXd v, h, z, band, lu;
  std::vector<double> block;
  RitzPairs converged;   // the Lanczos pairs
  RitzPairs candidates;  // everything Finish chooses from
};

struct LanczosOutcome {
  int iterations = 0;
  int restarts = 0;
  int basis_size = 0;
};

// The `count` smallest eigenpairs of L_sym on the complement of op.null_vectors and of the
// isolated nodes' unit vectors, into ws->converged.
StatusOr<LanczosOutcome> RunBlockLanczos(int count, const EigenSolverOptions& options,
                                         SolverWorkspace* ws) {
  const ShiftedLaplacian& op = ws->op;
  const Eigen::MatrixXd& locked = op.null_vectors;
  const int n = op.n;
  const int b = options.block_size;
  const int cap = std::min(n - static_cast<int>(locked.cols() + op.isolated.size()),
                           std::max(options.max_basis_size, count + 4 * b));
  // Ritz vectors kept at a restart: the wanted ones and half the spare room (at least a block:
  // keeping only the wanted ones stalls the iteration).
  const int keep = count + (cap - 2 * b - count) / 2;
  // ||L_sym + shift I|| <= 2 + shift turns a residual of the inverse into one of L_sym.
  const double norm_bound = 2.0 + op.shift;

  Rng rng(options.seed);
  Eigen::MatrixXd& v = ws->v;
  Eigen::MatrixXd& restart_band = ws->band;
  Eigen::MatrixXd& h = ws->h;  // Arnoldi columns: A V = V H + residual
  Eigen::MatrixXd& z = ws->z;
  v.resize(n, cap);
  h.setZero(cap, cap);
  z.resize(n, b);
  Eigen::MatrixXd coeff, r;
  Eigen::VectorXd theta;
  Eigen::MatrixXd ritz;
  std::vector<double>& block = ws->block;
  block.resize(static_cast<size_t>(n) * b);

  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < b; ++c) z(i, c) = rng.Normal();
  }
  for (const int i : op.isolated) z.row(i).setZero();
  if (!OrthonormaliseBlock(z, v, 0, 0, locked, op.isolated, rng, &coeff, &r)) {
    return Status::Internal("eigen solver: could not form a start block");
  }
  int dim = b;
  int coupled_from = 0;  // the next expansion's exact coefficients start at this column
  double bound_scale = 1.0;  // tightened when the explicit check disagrees with the estimate
  LanczosOutcome outcome;
  outcome.basis_size = cap;

  while (true) {
    if (outcome.iterations >= options.max_iterations) {
      return Status::Internal(fmt::format(
          "eigen solver: no convergence to tolerance {} within max_iterations = {} block steps",
          options.tolerance, options.max_iterations));
    }
    // Expand the newest block: z = A v[:, a:a+b].
    const int a = dim - b;
    for (int i = 0; i < n; ++i) {
      for (int c = 0; c < b; ++c) block[static_cast<size_t>(i) * b + c] = v(i, a + c);
    }
    SolveBlock(op, block.data(), b);
    for (int i = 0; i < n; ++i) {
      for (int c = 0; c < b; ++c) z(i, c) = block[static_cast<size_t>(i) * b + c];
    }
    ++outcome.iterations;
    if (!OrthonormaliseBlock(z, v, dim, coupled_from, locked, op.isolated, rng, &coeff, &r)) {
      return Status::Internal("eigen solver: the Krylov basis exhausted the space");
    }
    coupled_from = a;
    h.block(0, a, dim, b) = coeff;
    h.block(dim, a, b, b) = r;
    dim += b;

    // Rayleigh-Ritz on the complete columns [0, k); their residuals live in rows [k, k + b),
    // only in column block a.
    const int k = dim - b;
    if (k >= count) {
      const Eigen::MatrixXd hs = 0.5 * (h.topLeftCorner(k, k) + h.topLeftCorner(k, k).transpose());
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(hs);
      if (eig.info() != Eigen::Success) {
        return Status::Internal("eigen solver: the projected eigenproblem did not converge");
      }
      theta = eig.eigenvalues();
      ritz = eig.eigenvectors();
      const Eigen::MatrixXd r_last = h.block(k, a, b, b);
      // Ritz pair (theta, y = V s) of A = S^-1, S = L_sym + shift I: A y - theta y = q c with
      // q = v[:, k:k+b], c = r_last s[a:a+b]; multiplying by S gives the residual of L_sym,
      // (L_sym - mu) y = -S q c / theta with mu = 1 / theta - shift. Bounded cheaply by
      // ||S|| ||c|| / theta; computed exactly (one product with S) once the bound is near.
      const Eigen::MatrixXd coupling = r_last * ritz.block(a, k - count, b, count);
      double worst_bound = 0.0;
      for (int i = 0; i < count; ++i) {
        const double t = theta[k - count + i];
        worst_bound = t > 0.0 ? std::max(worst_bound, norm_bound * coupling.col(i).norm() / t)
                              : std::numeric_limits<double>::infinity();
      }
      const double target = bound_scale * options.tolerance;
      bool converged = worst_bound <= target;
      if (!converged && worst_bound <= kExactResidualGate * target) {
        const Eigen::MatrixXd sq = op.upper.selfadjointView<Eigen::Upper>() * v.middleCols(k, b);
        const Eigen::MatrixXd gram = sq.transpose() * sq;
        converged = true;
        for (int i = 0; i < count && converged; ++i) {
          const double t = theta[k - count + i];
          const double squared = std::max(0.0, coupling.col(i).dot(gram * coupling.col(i)));
          converged = std::sqrt(squared) / t <= target;
        }
      }
      if (converged) {
        RitzPairs& pairs = ws->converged;
        pairs.vectors.resize(n, count);
        pairs.vectors.noalias() = v.leftCols(k) * ritz.rightCols(count);
        EvaluatePairs(op, &pairs, &ws->lu);
        const double worst = *std::max_element(pairs.residuals.begin(), pairs.residuals.end());
        if (worst <= options.tolerance) return outcome;
        bound_scale *= 0.1;
      }

      // Thick restart when the next block would not fit: keep the `keep` largest Ritz vectors
      // and the newest block; the kept vectors' coupling to that block is r_last times their
      // last-block rows.
      if (dim + b > cap) {
        const Eigen::MatrixXd kept = ritz.rightCols(keep);
        // In place, a band of rows at a time: each row of the new basis depends on that row of
        // the old one only.
        for (int row = 0; row < n; row += kRestartRows) {
          const int rows = std::min(kRestartRows, n - row);
          restart_band.noalias() = v.block(row, 0, rows, k) * kept;
          v.block(row, 0, rows, keep) = restart_band;
        }
        for (int c = 0; c < b; ++c) v.col(keep + c) = v.col(k + c);
        h.setZero();
        h.topLeftCorner(keep, keep).diagonal() = theta.tail(keep);
        h.block(keep, 0, b, keep) = r_last * kept.middleRows(a, b);
        dim = keep + b;
        coupled_from = 0;
        ++outcome.restarts;
      }
    }
  }
}

// The `count` smallest pairs of L_sym on the nodes that have edges (the isolated ones are
// decoupled), densely: for graphs whose connected part is too small for the Krylov basis.
StatusOr<RitzPairs> SolveDense(const ShiftedLaplacian& op, int count) {
  const int n = op.n;
  std::vector<int> active_of_new(static_cast<size_t>(n), 0);
  for (const int i : op.isolated) active_of_new[i] = -1;
  std::vector<int> new_of_active;
  for (int i = 0; i < n; ++i) {
    if (active_of_new[i] == 0) {
      active_of_new[i] = static_cast<int>(new_of_active.size());
      new_of_active.push_back(i);
    }
  }
  const int m = static_cast<int>(new_of_active.size());
  if (m == 0) return EvaluatePairs(op, Eigen::MatrixXd(n, 0));
  Eigen::MatrixXd l = Eigen::MatrixXd::Zero(m, m);
  for (int a = 0; a < m; ++a) {
    for (SparseMatrixD::InnerIterator it(op.upper, new_of_active[a]); it; ++it) {
      const int b = active_of_new[it.index()];
      l(a, b) = l(b, a) = it.value();
    }
    l(a, a) -= op.shift;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(l);
  if (eig.info() != Eigen::Success) {
    return Status::Internal("eigen solver: the dense eigenproblem did not converge");
  }
  const int wanted = std::min(count, m);
  Eigen::MatrixXd u = Eigen::MatrixXd::Zero(n, wanted);
  for (int a = 0; a < m; ++a) u.row(new_of_active[a]) = eig.eigenvectors().row(a).head(wanted);
  return EvaluatePairs(op, std::move(u));
}

// The `count` smallest of `pairs`, sorted, signs fixed, in the caller's order and generalized,
// into out's eigenvalues, eigenvectors and summary residuals.
void Finish(const ShiftedLaplacian& op, const RitzPairs& pairs, int count,
            GeneralizedEigenResult* result) {
  const int n = op.n;
  std::vector<int> rank(static_cast<size_t>(pairs.values.size()));
  for (size_t k = 0; k < rank.size(); ++k) rank[k] = static_cast<int>(k);
  std::stable_sort(rank.begin(), rank.end(),
                   [&](int x, int y) { return pairs.values[x] < pairs.values[y]; });
  GeneralizedEigenResult& out = *result;
  out.eigenvalues.resize(count);
  out.eigenvectors.resize(n, count);
  out.summary.residuals.resize(static_cast<size_t>(count));
  for (int k = 0; k < count; ++k) {
    const int src = rank[k];
    out.eigenvalues[k] = pairs.values[src];
    out.summary.residuals[k] = pairs.residuals[src];
    auto u = pairs.vectors.col(src);
    Eigen::Index largest = 0;
    double magnitude = -1.0;
    for (int i = 0; i < n; ++i) {
      const int o = op.old_of_new[i];
      const double value = std::abs(u[i]) * op.inv_sqrt_degree[o];
      // Ties go to the lowest node of the caller's order.
      if (value > magnitude || (value == magnitude && o < largest)) {
        magnitude = value;
        largest = o;
      }
    }
    const double sign = u[op.new_of_old[largest]] < 0.0 ? -1.0 : 1.0;
    for (int o = 0; o < n; ++o) {
      out.eigenvectors(o, k) = sign * u[op.new_of_old[o]] * op.inv_sqrt_degree[o];
    }
  }
  out.summary.max_residual =
      count > 0 ? *std::max_element(out.summary.residuals.begin(), out.summary.residuals.end())
                : 0.0;
}

// `parts` side by side into *out (its storage reused when the sizes repeat).
void Concatenate(std::initializer_list<const RitzPairs*> parts, int n, RitzPairs* out) {
  Eigen::Index columns = 0;
  for (const RitzPairs* p : parts) columns += p->vectors.cols();
  out->vectors.resize(n, columns);
  out->values.resize(columns);
  out->residuals.clear();
  Eigen::Index at = 0;
  for (const RitzPairs* p : parts) {
    const Eigen::Index c = p->vectors.cols();
    out->vectors.middleCols(at, c) = p->vectors;
    out->values.segment(at, c) = p->values;
    out->residuals.insert(out->residuals.end(), p->residuals.begin(), p->residuals.end());
    at += c;
  }
}

// The solver after input checks, reusing `ws` (its `analyzed` flag must be cleared by the
// caller when w's pattern or the order differs from the last call's).
Status SolveChecked(const SparseMatrixD& w, int count, const EigenSolverOptions& options,
                    std::span<const int> order, SolverWorkspace* ws,
                    GeneralizedEigenResult* out) {
  const int n = static_cast<int>(w.rows());
  ShiftedLaplacian& op = ws->op;
  BuildShiftedLaplacian(w, order, options.shift, count, &op);
  // Isolated nodes' pairs (eigenvalue 1) are known; they displace any others above 1.
  const int num_isolated = static_cast<int>(op.isolated.size());
  Eigen::MatrixXd units = Eigen::MatrixXd::Zero(n, std::min(num_isolated, count));
  for (int k = 0; k < units.cols(); ++k) units(op.isolated[k], k) = 1.0;
  const RitzPairs unit_pairs = EvaluatePairs(op, std::move(units));

  EigenSolverSummary summary;
  summary.block_size = options.block_size;
  if (n - num_isolated < count + 4 * options.block_size) {
    HS_ASSIGN_OR_RETURN(const RitzPairs dense, SolveDense(op, count));
    Concatenate({&dense, &unit_pairs}, n, &ws->candidates);
    summary.dense = true;
  } else {
    const int num_null = static_cast<int>(op.null_vectors.cols());
    RitzPairs null_pairs = EvaluatePairs(op, op.null_vectors);
    // Their eigenvalue is 0 exactly (the Rayleigh quotient is rounding); stating it keeps them
    // first and in component order through the sort.
    null_pairs.values.setZero();
    summary.null_vectors = num_null;
    if (num_null < count) {
      HS_RETURN_IF_ERROR(FactorShiftedLaplacian(&op, &ws->llt, &ws->analyzed));
      HS_ASSIGN_OR_RETURN(const LanczosOutcome lanczos,
                          RunBlockLanczos(count - num_null, options, ws));
      Concatenate({&null_pairs, &ws->converged, &unit_pairs}, n, &ws->candidates);
      summary.iterations = lanczos.iterations;
      summary.restarts = lanczos.restarts;
      summary.operator_applications = lanczos.iterations * options.block_size;
      summary.basis_size = lanczos.basis_size;
      summary.factor_nonzeros = static_cast<int64_t>(op.l_vals.size()) + n;
    } else {
      Concatenate({&null_pairs}, n, &ws->candidates);
    }
  }
  Finish(op, ws->candidates, count, out);
  summary.residuals = std::move(out->summary.residuals);
  summary.max_residual = out->summary.max_residual;
  out->summary = std::move(summary);
  return Status::OK();
}

// ---------------------------------------------------------------------------------------------
// Oriented gradients.

// Sampled Gaussian (sum 1) and its derivative g'(t) = -t / sigma^2 g(t), taps -reach..reach.
void GaussianTaps(double sigma, std::vector<double>* g, std::vector<double>* dg) {
  const int reach = std::max(1, static_cast<int>(std::ceil(3.0 * sigma)));
  g->resize(2 * reach + 1);
  dg->resize(2 * reach + 1);
  double sum = 0.0;
  for (int t = -reach; t <= reach; ++t) {
    (*g)[t + reach] = std::exp(-0.5 * t * t / (sigma * sigma));
    sum += (*g)[t + reach];
  }
  for (int t = -reach; t <= reach; ++t) {
    (*g)[t + reach] /= sum;
    (*dg)[t + reach] = -t / (sigma * sigma) * (*g)[t + reach];
  }
}

// out(x, y) = sum_t taps[t] in(x + t, y), borders replicated.
void CorrelateRows(const std::vector<double>& in, int width, int height,
                   const std::vector<double>& taps, std::vector<double>* out) {
  const int reach = static_cast<int>(taps.size() / 2);
  out->resize(in.size());
  std::vector<double> padded(static_cast<size_t>(width + 2 * reach));
  for (int y = 0; y < height; ++y) {
    const double* row = in.data() + static_cast<size_t>(y) * width;
    for (int x = -reach; x < width + reach; ++x) {
      padded[x + reach] = row[std::clamp(x, 0, width - 1)];
    }
    double* dst = out->data() + static_cast<size_t>(y) * width;
    for (int x = 0; x < width; ++x) {
      double s = 0.0;
      for (int t = 0; t <= 2 * reach; ++t) s += taps[t] * padded[x + t];
      dst[x] = s;
    }
  }
}

// out(x, y) = sum_t taps[t] in(x, y + t), borders replicated.
void CorrelateColumns(const std::vector<double>& in, int width, int height,
                      const std::vector<double>& taps, std::vector<double>* out) {
  const int reach = static_cast<int>(taps.size() / 2);
  out->assign(in.size(), 0.0);
  for (int y = 0; y < height; ++y) {
    double* dst = out->data() + static_cast<size_t>(y) * width;
    for (int t = -reach; t <= reach; ++t) {
      const double* src = in.data() + static_cast<size_t>(std::clamp(y + t, 0, height - 1)) * width;
      const double tap = taps[t + reach];
      for (int x = 0; x < width; ++x) dst[x] += tap * src[x];
    }
  }
}

// Scratch of the gradients, kept by a workspace.
struct GradientScratch {
  std::vector<double> acc;  // per orientation, per pixel
  std::vector<double> vec, smooth, gx, gy;
};

// sPb per orientation from eigenpairs 1..count-1 of `eig` (grid width x height) into
// `responses` (images of the right size and type are overwritten in place).
void OrientedGradients(const GeneralizedEigenResult& eig, int width, int height,
                       const SpectralOptions& options, GradientScratch* scratch,
                       std::vector<cv::Mat>* responses) {
  const int n = width * height;
  const int count = static_cast<int>(eig.eigenvalues.size());
  std::vector<double> g, dg;
  GaussianTaps(options.derivative_sigma, &g, &dg);
  const int num_o = options.num_orientations;
  std::vector<double> sin_o(num_o), cos_o(num_o);
  for (int o = 0; o < num_o; ++o) {
    const double theta = o * std::numbers::pi / num_o;
    sin_o[o] = std::sin(theta);
    cos_o[o] = std::cos(theta);
  }
  // B: the largest response of the steered 2D kernel to an image in [0, 1] is the sum of its
  // positive taps (it sums to 0, so that equals the sum of its negative ones).
  double bound = 0.0;
  const int taps = static_cast<int>(g.size());
  for (int o = 0; o < num_o; ++o) {
    double positive = 0.0;
    for (int ty = 0; ty < taps; ++ty) {
      for (int tx = 0; tx < taps; ++tx) {
        positive += std::max(0.0, sin_o[o] * dg[tx] * g[ty] + cos_o[o] * g[tx] * dg[ty]);
      }
    }
    bound = std::max(bound, positive);
  }

  std::vector<double>& acc = scratch->acc;
  acc.assign(static_cast<size_t>(n) * num_o, 0.0);
  std::vector<double>& vec = scratch->vec;
  std::vector<double>& smooth = scratch->smooth;
  std::vector<double>& gx = scratch->gx;
  std::vector<double>& gy = scratch->gy;
  vec.resize(static_cast<size_t>(n));
  double weight_sum = 0.0;
  for (int k = 1; k < count; ++k) {
    const double weight = 1.0 / std::sqrt(std::max(eig.eigenvalues[k], kMinWeightEigenvalue));
    weight_sum += weight;
    const auto column = eig.eigenvectors.col(k);
    const double lo = column.minCoeff(), hi = column.maxCoeff();
    if (!(hi > lo)) continue;
    // Rescaling to [0, 1] only scales the gradients (the offset does not differentiate).
    const double scale = weight / (hi - lo);
    for (int i = 0; i < n; ++i) vec[i] = column[i];
    CorrelateColumns(vec, width, height, g, &smooth);
    CorrelateRows(smooth, width, height, dg, &gx);
    CorrelateRows(vec, width, height, g, &smooth);
    CorrelateColumns(smooth, width, height, dg, &gy);
    for (int o = 0; o < num_o; ++o) {
      double* a = acc.data() + static_cast<size_t>(o) * n;
      const double s = sin_o[o], c = cos_o[o];
      for (int i = 0; i < n; ++i) a[i] += scale * std::abs(s * gx[i] + c * gy[i]);
    }
  }
  const double normaliser = 1.0 / (bound * weight_sum);
  responses->resize(static_cast<size_t>(num_o));
  for (int o = 0; o < num_o; ++o) {
    cv::Mat& image = (*responses)[o];
    image.create(height, width, CV_32FC1);
    for (int y = 0; y < height; ++y) {
      float* row = image.ptr<float>(y);
      const double* a = acc.data() + static_cast<size_t>(o) * n + static_cast<size_t>(y) * width;
      for (int x = 0; x < width; ++x) {
        row[x] = static_cast<float>(std::min(1.0, a[x] * normaliser));
      }
    }
  }
}

}  // namespace spectral_internal

using namespace spectral_internal;

// ---------------------------------------------------------------------------------------------
// Public functions.

Status AffinityOptions::Check() const {
  if (!(radius >= 1.0 && radius <= 8.0)) {
    return Status::InvalidArgument(fmt::format("radius: {}, want grid pixels in [1, 8]", radius));
  }
  if (!(rho > 0.0 && rho <= 100.0)) {
    return Status::InvalidArgument(fmt::format("rho: {}, want a scale in (0, 100]", rho));
  }
  return Status::OK();
}

StatusOr<Eigen::SparseMatrix<double>> InterveningContourAffinity(const cv::Mat& edge_strength,
                                                                 const AffinityOptions& options) {
  HS_RETURN_IF_ERROR(options.Check());
  HS_RETURN_IF_ERROR(CheckEdgeStrength(edge_strength));
  AffinityScratch scratch;
  SparseMatrixD w;
  BuildAffinity(edge_strength, options, &scratch, &w);
  return w;
}

StatusOr<std::vector<int>> GridNestedDissectionOrder(int width, int height, double radius) {
  if (width < 1 || height < 1) {
    return Status::InvalidArgument(
        fmt::format("width, height: {} x {}, want at least 1 x 1", width, height));
  }
  if (!(radius >= 1.0 && radius <= 8.0)) {
    return Status::InvalidArgument(fmt::format("radius: {}, want grid pixels in [1, 8]", radius));
  }
  std::vector<int> order;
  order.reserve(static_cast<size_t>(width) * height);
  Dissect(width, static_cast<int>(std::floor(radius)), 0, width, 0, height, &order);
  return order;
}

Status EigenSolverOptions::Check() const {
  if (!(tolerance >= 1e-13 && tolerance <= 1e-1)) {
    return Status::InvalidArgument(
        fmt::format("tolerance: {}, want a residual in [1e-13, 1e-1]", tolerance));
  }
  if (max_iterations < 1) {
    return Status::InvalidArgument(
        fmt::format("max_iterations: {}, want a count >= 1", max_iterations));
  }
  if (block_size < 1 || block_size > 16) {
    return Status::InvalidArgument(fmt::format("block_size: {}, want [1, 16]", block_size));
  }
  if (max_basis_size < 1 || max_basis_size > 1024) {
    return Status::InvalidArgument(
        fmt::format("max_basis_size: {}, want [1, 1024]", max_basis_size));
  }
  if (!(shift > 0.0 && shift <= 1e-2)) {
    return Status::InvalidArgument(fmt::format("shift: {}, want (0, 1e-2]", shift));
  }
  return Status::OK();
}

StatusOr<GeneralizedEigenResult> SmallestGeneralizedEigenvectors(
    const Eigen::SparseMatrix<double>& w, int count, const EigenSolverOptions& options,
    std::span<const int> elimination_order) {
  HS_RETURN_IF_ERROR(options.Check());
  if (w.rows() != w.cols() || w.rows() < 1) {
    return Status::InvalidArgument(
        fmt::format("w: {} x {}, want a non-empty square matrix", w.rows(), w.cols()));
  }
  if (w.rows() > std::numeric_limits<int>::max() / 2) {
    return Status::InvalidArgument(fmt::format("w: {} nodes is too many", w.rows()));
  }
  const int n = static_cast<int>(w.rows());
  if (count < 1 || count > n) {
    return Status::InvalidArgument(
        fmt::format("count: {}, want [1, {}] (the nodes of w)", count, n));
  }
  for (int j = 0; j < n; ++j) {
    for (SparseMatrixD::InnerIterator it(w, j); it; ++it) {
      if (!(it.value() >= 0.0) || !std::isfinite(it.value())) {
        return Status::InvalidArgument(fmt::format(
            "w: entry ({}, {}) = {}, want finite and >= 0", it.index(), j, it.value()));
      }
    }
  }
  const SparseMatrixD transposed = w.transpose();
  const SparseMatrixD difference = w - transposed;
  for (int j = 0; j < n; ++j) {
    for (SparseMatrixD::InnerIterator it(difference, j); it; ++it) {
      if (it.value() != 0.0) {
        return Status::InvalidArgument(fmt::format(
            "w: not symmetric: entries ({0}, {1}) and ({1}, {0}) differ", it.index(), j));
      }
    }
  }
  if (!elimination_order.empty()) {
    if (elimination_order.size() != static_cast<size_t>(n)) {
      return Status::InvalidArgument(fmt::format(
          "elimination_order: {} entries, want 0 or {}", elimination_order.size(), n));
    }
    std::vector<char> seen(static_cast<size_t>(n), 0);
    for (const int i : elimination_order) {
      if (i < 0 || i >= n || seen[i]) {
        return Status::InvalidArgument(
            fmt::format("elimination_order: {} is out of range or repeated", i));
      }
      seen[i] = 1;
    }
    SolverWorkspace ws;
    GeneralizedEigenResult out;
    HS_RETURN_IF_ERROR(SolveChecked(w, count, options, elimination_order, &ws, &out));
    return out;
  }
  // AMD on the pattern of L_sym: Eigen's minimum degree needs the diagonal present (without
  // it the fill here is ~5x worse). Eigen's orderings return the inverse permutation (position
  // k holds the node eliminated k-th), which is an elimination order as SolveChecked takes it.
  SparseMatrixD identity(n, n);
  identity.setIdentity();
  const SparseMatrixD pattern = w + identity;
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> amd_order;
  Eigen::AMDOrdering<int> amd;
  amd(pattern, amd_order);
  const std::vector<int> order(amd_order.indices().data(), amd_order.indices().data() + n);
  SolverWorkspace ws;
  GeneralizedEigenResult out;
  HS_RETURN_IF_ERROR(SolveChecked(w, count, options, order, &ws, &out));
  return out;
}

Status SpectralOptions::Check() const {
  if (num_vectors < 1 || num_vectors > 128) {
    return Status::InvalidArgument(fmt::format("num_vectors: {}, want [1, 128]", num_vectors));
  }
  if (num_orientations < 1 || num_orientations > 32) {
    return Status::InvalidArgument(
        fmt::format("num_orientations: {}, want [1, 32]", num_orientations));
  }
  if (!(derivative_sigma >= 0.5 && derivative_sigma <= 8.0)) {
    return Status::InvalidArgument(fmt::format(
        "derivative_sigma: {}, want grid pixels in [0.5, 8]", derivative_sigma));
  }
  if (Status s = affinity.Check(); !s.ok()) {
    return Status::InvalidArgument("affinity." + s.message());
  }
  if (Status s = solver.Check(); !s.ok()) return Status::InvalidArgument("solver." + s.message());
  return Status::OK();
}

struct SpectralWorkspace::Buffers {
  AffinityScratch affinity;
  SparseMatrixD w;
  // The elimination order and the grid it is for; solver.analyzed is valid for it.
  int order_width = 0;
  int order_height = 0;
  double order_radius = 0.0;
  std::vector<int> order;
  SolverWorkspace solver;
  GeneralizedEigenResult eig;
  GradientScratch gradients;
};

SpectralWorkspace::SpectralWorkspace() : buffers_(std::make_unique<Buffers>()) {}
SpectralWorkspace::~SpectralWorkspace() = default;
SpectralWorkspace::SpectralWorkspace(SpectralWorkspace&&) noexcept = default;
SpectralWorkspace& SpectralWorkspace::operator=(SpectralWorkspace&&) noexcept = default;

StatusOr<SpectralBoundaries> ComputeSpectralBoundaries(const cv::Mat& edge_strength,
                                                       const SpectralOptions& options) {
  SpectralWorkspace workspace;
  SpectralBoundaries out;
  HS_RETURN_IF_ERROR(ComputeSpectralBoundaries(edge_strength, options, workspace, &out));
  return out;
}

Status ComputeSpectralBoundaries(const cv::Mat& edge_strength, const SpectralOptions& options,
                                 SpectralWorkspace& workspace, SpectralBoundaries* out) {
  HS_RETURN_IF_ERROR(options.Check());
  HS_RETURN_IF_ERROR(CheckEdgeStrength(edge_strength));
  if (out == nullptr) return Status::InvalidArgument("out: null");
  const int width = edge_strength.cols, height = edge_strength.rows;
  const int n = width * height;
  const int count = options.num_vectors + 1;
  if (count > n) {
    return Status::InvalidArgument(fmt::format(
        "num_vectors: {} (+1 constant vector) exceeds the {} pixels of edge_strength",
        options.num_vectors, n));
  }
  if (!workspace.buffers_) workspace.buffers_ = std::make_unique<SpectralWorkspace::Buffers>();
  SpectralWorkspace::Buffers& buf = *workspace.buffers_;

  BuildAffinity(edge_strength, options.affinity, &buf.affinity, &buf.w);
  // W's pattern, hence the factor's, depends on the grid and the radius only.
  if (buf.order.empty() || buf.order_width != width || buf.order_height != height ||
      buf.order_radius != options.affinity.radius) {
    HS_ASSIGN_OR_RETURN(buf.order,
                        GridNestedDissectionOrder(width, height, options.affinity.radius));
    buf.order_width = width;
    buf.order_height = height;
    buf.order_radius = options.affinity.radius;
    buf.solver.analyzed = false;
  }
  HS_RETURN_IF_ERROR(SolveChecked(buf.w, count, options.solver, buf.order, &buf.solver, &buf.eig));

  const GeneralizedEigenResult& eig = buf.eig;
  out->solver = eig.summary;
  out->eigenvalues.assign(eig.eigenvalues.data(), eig.eigenvalues.data() + count);
  out->eigenvectors.resize(static_cast<size_t>(count));
  for (int k = 0; k < count; ++k) {
    cv::Mat& image = out->eigenvectors[k];
    image.create(height, width, CV_32FC1);
    for (int y = 0; y < height; ++y) {
      float* row = image.ptr<float>(y);
      for (int x = 0; x < width; ++x) {
        row[x] = static_cast<float>(eig.eigenvectors(y * width + x, k));
      }
    }
  }
  OrientedGradients(eig, width, height, options, &buf.gradients, &out->responses);
  return Status::OK();
}

}  // namespace hs
