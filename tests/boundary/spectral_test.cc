// Tests for the spectral boundary cue: the intervening-contour affinity (values, symmetry, the
// supercover rule), the nested-dissection order, the shift-invert block Lanczos solver against a
// dense generalized solver (random graph, repeated eigenvalues, disconnected graphs, isolated
// nodes, the dense path, non-convergence), and sPb (a line splits the second eigenvector and
// makes sPb peak on it at the line's orientation; range, determinism, input errors).
// Thread-safety: single-threaded.
#include "lib/boundary/spectral.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <tuple>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "lib/core/rng.h"

namespace hs {
namespace {

using SparseMatrixD = Eigen::SparseMatrix<double>;

// Symmetric random weights in [0.1, 1) between grid pixels within `radius`.
SparseMatrixD RandomGridGraph(int width, int height, double radius, uint64_t seed) {
  Rng rng(seed);
  std::vector<Eigen::Triplet<double>> triplets;
  const int reach = static_cast<int>(radius);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      for (int dy = 0; dy <= reach; ++dy) {
        for (int dx = -reach; dx <= reach; ++dx) {
          if ((dy == 0 && dx <= 0) || dx * dx + dy * dy > radius * radius) continue;
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || xx >= width || yy >= height) continue;
          const double w = rng.Uniform(0.1, 1.0);
          triplets.emplace_back(y * width + x, yy * width + xx, w);
          triplets.emplace_back(yy * width + xx, y * width + x, w);
        }
      }
    }
  }
  SparseMatrixD w(width * height, width * height);
  w.setFromTriplets(triplets.begin(), triplets.end());
  return w;
}

// The 4-neighbour grid with unit weights: its mirror symmetries make eigenvalues repeat exactly.
SparseMatrixD UniformGrid(int width, int height) {
  std::vector<Eigen::Triplet<double>> triplets;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const int i = y * width + x;
      if (x + 1 < width) {
        triplets.emplace_back(i, i + 1, 1.0);
        triplets.emplace_back(i + 1, i, 1.0);
      }
      if (y + 1 < height) {
        triplets.emplace_back(i, i + width, 1.0);
        triplets.emplace_back(i + width, i, 1.0);
      }
    }
  }
  SparseMatrixD w(width * height, width * height);
  w.setFromTriplets(triplets.begin(), triplets.end());
  return w;
}

cv::Mat SceneEdges(int width, int height, uint64_t seed);

Eigen::VectorXd Degrees(const SparseMatrixD& w) {
  return Eigen::MatrixXd(w).rowwise().sum();
}

// (D - W) v = lambda D v solved densely; vectors D-normalised.
struct DenseSolution {
  Eigen::VectorXd values;
  Eigen::MatrixXd vectors;
};
DenseSolution SolveDensely(const SparseMatrixD& w) {
  const Eigen::MatrixXd wd(w);
  const Eigen::VectorXd d = Degrees(w);
  const Eigen::MatrixXd dm = d.asDiagonal();
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> eig(dm - wd, dm);
  DenseSolution out{eig.eigenvalues(), eig.eigenvectors()};
  for (int k = 0; k < out.vectors.cols(); ++k) {
    out.vectors.col(k) /= std::sqrt(out.vectors.col(k).dot(dm * out.vectors.col(k)));
  }
  return out;
}

// Checks every returned pair against the dense solution: eigenvalues, eigenvectors (clusters of
// close eigenvalues compared as subspaces), residuals of the generalized problem, D-norms.
void ExpectMatchesDense(const SparseMatrixD& w, const GeneralizedEigenResult& result,
                        double tolerance) {
  const DenseSolution dense = SolveDensely(w);
  const Eigen::VectorXd d = Degrees(w);
  const Eigen::MatrixXd wd(w);
  const int count = static_cast<int>(result.eigenvalues.size());
  // Both solvers' eigenvalues lie within their residuals of L_sym's (a Rayleigh quotient of a
  // unit vector with residual r is within r of an eigenvalue); 1e-12 covers the dense rounding.
  for (int k = 0; k < count; ++k) {
    EXPECT_NEAR(result.eigenvalues[k], dense.values[k], tolerance + 1e-12) << "pair " << k;
    if (k > 0) {
      EXPECT_LE(result.eigenvalues[k - 1], result.eigenvalues[k]);
    }
  }
  // Vectors: an eigenvalue cluster (neighbours closer than 1e-6) is compared as a subspace. By
  // Davis-Kahan the angle to the true subspace is below residual / gap, the gap being to the
  // nearest eigenvalue outside the cluster; 1e-9 covers rounding.
  int begin = 0;
  while (begin < count) {
    int end = begin + 1;
    while (end < count && dense.values[end] - dense.values[end - 1] < 1e-6) ++end;
    // A cluster that the wanted count cuts is extended with the dense solution's next pairs.
    int dense_end = end;
    while (dense_end < dense.values.size() &&
           dense.values[dense_end] - dense.values[dense_end - 1] < 1e-6) {
      ++dense_end;
    }
    double gap = std::numeric_limits<double>::infinity();
    if (begin > 0) gap = std::min(gap, dense.values[begin] - dense.values[begin - 1]);
    if (dense_end < dense.values.size()) {
      gap = std::min(gap, dense.values[dense_end] - dense.values[dense_end - 1]);
    }
    const Eigen::MatrixXd got = result.eigenvectors.middleCols(begin, end - begin);
    const Eigen::MatrixXd want = dense.vectors.middleCols(begin, dense_end - begin);
    // sin(angle) of each returned vector to the true cluster subspace.
    const Eigen::MatrixXd projected = want * (want.transpose() * d.asDiagonal() * got);
    for (int c = 0; c < got.cols(); ++c) {
      const Eigen::VectorXd off = got.col(c) - projected.col(c);
      const double sine = std::sqrt(off.dot(d.asDiagonal() * off));
      EXPECT_LE(sine, tolerance / gap + 1e-9) << "pair " << begin + c << ", gap " << gap;
    }
    begin = end;
  }
  // (D - W) v - lambda D v = D^1/2 (L_sym u - lambda u): within sqrt(max degree) of the
  // reported residual, which is below the tolerance; D-normalised to rounding.
  const double scale = std::sqrt(d.maxCoeff());
  for (int k = 0; k < count; ++k) {
    const Eigen::VectorXd v = result.eigenvectors.col(k);
    const Eigen::VectorXd r =
        d.asDiagonal() * v - wd * v - result.eigenvalues[k] * (d.asDiagonal() * v);
    EXPECT_LE(r.norm(), scale * tolerance * (1 + 1e-6) + 1e-12) << "pair " << k;
    EXPECT_LE(result.summary.residuals[k], tolerance) << "pair " << k;
    EXPECT_NEAR(v.dot(d.asDiagonal() * v), 1.0, 1e-12) << "pair " << k;
  }
}

TEST(SpectralSolverTest, MatchesDenseSolverOnRandomGridGraph) {
  const SparseMatrixD w = RandomGridGraph(12, 10, 2.0, 7);
  EigenSolverOptions options;
  options.tolerance = 1e-10;
  const StatusOr<std::vector<int>> order = GridNestedDissectionOrder(12, 10, 2.0);
  ASSERT_TRUE(order.ok());
  const StatusOr<GeneralizedEigenResult> result =
      SmallestGeneralizedEigenvectors(w, 8, options, *order);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_FALSE(result->summary.dense);
  EXPECT_GT(result->summary.iterations, 0);
  EXPECT_GT(result->summary.factor_nonzeros, 0);
  ExpectMatchesDense(w, *result, options.tolerance);

  // The first pair: eigenvalue 0 (rounding: ~1e-16 per entry of L_sym), the constant vector
  // 1 / sqrt(vol) (positive: the sign convention makes the largest entry positive).
  const double volume = Degrees(w).sum();
  EXPECT_NEAR(result->eigenvalues[0], 0.0, 1e-12);
  for (int i = 0; i < w.rows(); ++i) {
    EXPECT_NEAR(result->eigenvectors(i, 0), 1.0 / std::sqrt(volume), 1e-9) << "node " << i;
  }
}

TEST(SpectralSolverTest, AmdOrderAndBlockSizesGiveTheSameEigenvalues) {
  const SparseMatrixD w = RandomGridGraph(12, 10, 2.0, 11);
  for (const int block_size : {1, 2, 3, 4, 8}) {
    EigenSolverOptions options;
    options.tolerance = 1e-10;
    options.block_size = block_size;
    // Without an order: AMD.
    const StatusOr<GeneralizedEigenResult> result = SmallestGeneralizedEigenvectors(w, 6, options);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    EXPECT_EQ(result->summary.block_size, block_size);
    ExpectMatchesDense(w, *result, options.tolerance);
  }
}

TEST(SpectralSolverTest, AmdAndNestedDissectionFillAlike) {
  // A 60 x 45 image graph: both orders give factors of similar size (a wrong or degraded
  // ordering is several times larger), and the same eigenvalues.
  const StatusOr<SparseMatrixD> w = InterveningContourAffinity(SceneEdges(60, 45, 2), {});
  ASSERT_TRUE(w.ok());
  const StatusOr<std::vector<int>> order = GridNestedDissectionOrder(60, 45, 1.5);
  ASSERT_TRUE(order.ok());
  const StatusOr<GeneralizedEigenResult> nd = SmallestGeneralizedEigenvectors(*w, 9, {}, *order);
  const StatusOr<GeneralizedEigenResult> amd = SmallestGeneralizedEigenvectors(*w, 9, {});
  ASSERT_TRUE(nd.ok() && amd.ok());
  EXPECT_LT(amd->summary.factor_nonzeros, 1.5 * nd->summary.factor_nonzeros);
  EXPECT_LT(nd->summary.factor_nonzeros, 1.5 * amd->summary.factor_nonzeros);
  // Both within the default tolerance 1e-6 of L_sym's eigenvalues.
  for (int k = 0; k < 9; ++k) EXPECT_NEAR(nd->eigenvalues[k], amd->eigenvalues[k], 2e-6);
}

TEST(SpectralSolverTest, FindsRepeatedEigenvalues) {
  // 9 x 9 grid: the x <-> y mirror gives every mode (p, q), p != q, a twin (q, p).
  const SparseMatrixD w = UniformGrid(9, 9);
  const DenseSolution dense = SolveDensely(w);
  ASSERT_LT(dense.values[2] - dense.values[1], 1e-12);  // the test's premise: a repeated pair
  EigenSolverOptions options;
  options.tolerance = 1e-10;
  const StatusOr<GeneralizedEigenResult> result = SmallestGeneralizedEigenvectors(w, 9, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ExpectMatchesDense(w, *result, options.tolerance);
}

TEST(SpectralSolverTest, RestartsWhenTheBasisIsSmall) {
  const SparseMatrixD w = RandomGridGraph(20, 16, 1.5, 3);
  EigenSolverOptions options;
  options.tolerance = 1e-10;
  options.max_basis_size = 16;  // raised to 9 + 4 * 2 = 17 (one of the 10 is the null vector)
  const StatusOr<GeneralizedEigenResult> result = SmallestGeneralizedEigenvectors(w, 10, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_GT(result->summary.restarts, 0);
  ExpectMatchesDense(w, *result, options.tolerance);
}

TEST(SpectralSolverTest, SolvesTinyGraphsDensely) {
  const SparseMatrixD w = RandomGridGraph(3, 3, 1.5, 5);
  EigenSolverOptions options;
  const StatusOr<GeneralizedEigenResult> result = SmallestGeneralizedEigenvectors(w, 3, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_TRUE(result->summary.dense);
  // The dense solver's residuals are rounding, far below any tolerance.
  ExpectMatchesDense(w, *result, 1e-12);
}

TEST(SpectralSolverTest, ComponentsAndIsolatedNodes) {
  // Two 6 x 5 grids side by side with no edge between them, and node 60 with no edge at all.
  const SparseMatrixD a = RandomGridGraph(6, 5, 1.5, 21);
  const SparseMatrixD b = RandomGridGraph(6, 5, 1.5, 22);
  std::vector<Eigen::Triplet<double>> triplets;
  for (int j = 0; j < 30; ++j) {
    for (SparseMatrixD::InnerIterator it(a, j); it; ++it) {
      triplets.emplace_back(it.index(), j, it.value());
    }
    for (SparseMatrixD::InnerIterator it(b, j); it; ++it) {
      triplets.emplace_back(it.index() + 30, j + 30, it.value());
    }
  }
  SparseMatrixD w(61, 61);
  w.setFromTriplets(triplets.begin(), triplets.end());
  EigenSolverOptions options;
  options.tolerance = 1e-10;
  const StatusOr<GeneralizedEigenResult> result = SmallestGeneralizedEigenvectors(w, 5, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  // Two components: eigenvalue 0 twice, both vectors constant on each component.
  EXPECT_NEAR(result->eigenvalues[0], 0.0, 1e-12);
  EXPECT_NEAR(result->eigenvalues[1], 0.0, 1e-12);
  for (int k = 0; k < 2; ++k) {
    for (int i = 1; i < 30; ++i) {
      EXPECT_NEAR(result->eigenvectors(i, k), result->eigenvectors(0, k), 1e-8);
      EXPECT_NEAR(result->eigenvectors(30 + i, k), result->eigenvectors(30, k), 1e-8);
    }
  }
  // The isolated node has its own eigenvalue 1 (beyond the 5 smallest, which are < 1 here) and
  // is 0 in every other eigenvector (they are D-orthogonal to its unit vector).
  EXPECT_LT(result->eigenvalues[4], 0.9);
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(result->eigenvectors(60, k), 0.0, 1e-8) << "pair " << k;
  EXPECT_LE(result->summary.max_residual, options.tolerance);
  EXPECT_FALSE(result->summary.dense);
  EXPECT_EQ(result->summary.null_vectors, 2);
}

TEST(SpectralSolverTest, MoreComponentsThanWanted) {
  // 50 separate pairs of nodes: the 5 smallest are 5 of the 50 null vectors, one per pair (the
  // first pairs, by lowest node), found without iterating.
  std::vector<Eigen::Triplet<double>> triplets;
  for (int p = 0; p < 50; ++p) {
    triplets.emplace_back(2 * p, 2 * p + 1, 0.5 + 0.01 * p);
    triplets.emplace_back(2 * p + 1, 2 * p, 0.5 + 0.01 * p);
  }
  SparseMatrixD w(100, 100);
  w.setFromTriplets(triplets.begin(), triplets.end());
  const StatusOr<GeneralizedEigenResult> result = SmallestGeneralizedEigenvectors(w, 5, {});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_EQ(result->summary.null_vectors, 5);
  EXPECT_EQ(result->summary.iterations, 0);
  for (int k = 0; k < 5; ++k) {
    EXPECT_NEAR(result->eigenvalues[k], 0.0, 1e-15);
    // Pair k: both nodes 1 / sqrt(2 w), v^T D v = 1; 0 elsewhere.
    const double value = 1.0 / std::sqrt(2.0 * (0.5 + 0.01 * k));
    for (int i = 0; i < 100; ++i) {
      EXPECT_NEAR(result->eigenvectors(i, k), i / 2 == k ? value : 0.0, 1e-15) << k << " " << i;
    }
  }
}

TEST(SpectralSolverTest, EdgelessGraph) {
  // Every node is isolated: eigenvalue 1 each (the degree floor is 1 here), unit vectors, and
  // no dense problem of the graph's size.
  const SparseMatrixD w(20000, 20000);
  const StatusOr<GeneralizedEigenResult> result = SmallestGeneralizedEigenvectors(w, 3, {});
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(result->eigenvalues[k], 1.0, 1e-15);
    EXPECT_EQ(result->eigenvectors(k, k), 1.0);
    EXPECT_EQ(result->eigenvectors.col(k).cwiseAbs().sum(), 1.0);
  }
}

TEST(SpectralSolverTest, ReportsNonConvergence) {
  const SparseMatrixD w = RandomGridGraph(20, 16, 1.5, 3);
  EigenSolverOptions options;
  options.tolerance = 1e-13;
  options.max_iterations = 1;
  const StatusOr<GeneralizedEigenResult> result = SmallestGeneralizedEigenvectors(w, 10, options);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), StatusCode::kInternal);
  EXPECT_NE(result.status().message().find("max_iterations"), std::string::npos)
      << result.status().ToString();
}

void ExpectInvalid(const Status& status, const std::string& field) {
  EXPECT_TRUE(status.IsInvalidArgument()) << status.ToString();
  EXPECT_NE(status.message().find(field), std::string::npos)
      << "want '" << field << "' in: " << status.ToString();
}

TEST(SpectralSolverTest, RejectsBadInput) {
  const SparseMatrixD w = RandomGridGraph(5, 4, 1.5, 1);
  ExpectInvalid(SmallestGeneralizedEigenvectors(SparseMatrixD(4, 5), 1).status(), "w:");
  ExpectInvalid(SmallestGeneralizedEigenvectors(SparseMatrixD(0, 0), 1).status(), "w:");
  ExpectInvalid(SmallestGeneralizedEigenvectors(w, 0).status(), "count");
  ExpectInvalid(SmallestGeneralizedEigenvectors(w, 21).status(), "count");

  SparseMatrixD negative = w;
  negative.coeffRef(1, 0) = -1.0;
  negative.coeffRef(0, 1) = -1.0;
  ExpectInvalid(SmallestGeneralizedEigenvectors(negative, 2).status(), "w:");
  SparseMatrixD not_finite = w;
  not_finite.coeffRef(1, 0) = std::numeric_limits<double>::quiet_NaN();
  not_finite.coeffRef(0, 1) = std::numeric_limits<double>::quiet_NaN();
  ExpectInvalid(SmallestGeneralizedEigenvectors(not_finite, 2).status(), "w:");
  SparseMatrixD asymmetric = w;
  asymmetric.coeffRef(1, 0) += 0.5;
  ExpectInvalid(SmallestGeneralizedEigenvectors(asymmetric, 2).status(), "symmetric");

  std::vector<int> short_order = {0, 1, 2};
  ExpectInvalid(SmallestGeneralizedEigenvectors(w, 2, {}, short_order).status(),
                "elimination_order");
  std::vector<int> repeated(20, 0);
  for (int i = 0; i < 20; ++i) repeated[i] = i;
  repeated[5] = 4;
  ExpectInvalid(SmallestGeneralizedEigenvectors(w, 2, {}, repeated).status(),
                "elimination_order");

  const auto with = [&](auto change) {
    EigenSolverOptions options;
    change(options);
    return SmallestGeneralizedEigenvectors(w, 2, options).status();
  };
  ExpectInvalid(with([](EigenSolverOptions& o) { o.tolerance = 0.0; }), "tolerance");
  ExpectInvalid(with([](EigenSolverOptions& o) { o.tolerance = 1.0; }), "tolerance");
  ExpectInvalid(with([](EigenSolverOptions& o) { o.max_iterations = 0; }), "max_iterations");
  ExpectInvalid(with([](EigenSolverOptions& o) { o.block_size = 0; }), "block_size");
  ExpectInvalid(with([](EigenSolverOptions& o) { o.block_size = 17; }), "block_size");
  ExpectInvalid(with([](EigenSolverOptions& o) { o.max_basis_size = 0; }), "max_basis_size");
  ExpectInvalid(with([](EigenSolverOptions& o) { o.max_basis_size = 5000; }), "max_basis_size");
  ExpectInvalid(with([](EigenSolverOptions& o) { o.shift = 0.0; }), "shift");
  ExpectInvalid(with([](EigenSolverOptions& o) { o.shift = 0.5; }), "shift");
}

// ---------------------------------------------------------------------------------------------

cv::Mat Constant(int width, int height, float value) {
  return cv::Mat(height, width, CV_32FC1, cv::Scalar(value));
}

double Entry(const SparseMatrixD& w, int width, int x0, int y0, int x1, int y1) {
  return w.coeff(y0 * width + x0, y1 * width + x1);
}

TEST(SpectralAffinityTest, InterveningContourValues) {
  const int width = 9, height = 7;
  cv::Mat e = Constant(width, height, 0.2f);
  for (int y = 0; y < height; ++y) e.at<float>(y, 4) = 1.0f;
  AffinityOptions options;
  options.radius = 2.0;
  options.rho = 0.1;
  const StatusOr<SparseMatrixD> w = InterveningContourAffinity(e, options);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  ASSERT_EQ(w->rows(), width * height);

  // Exactly symmetric, no diagonal, and the disc's 12 neighbours at an interior pixel.
  const SparseMatrixD difference = *w - SparseMatrixD(w->transpose());
  for (int j = 0; j < difference.outerSize(); ++j) {
    for (SparseMatrixD::InnerIterator it(difference, j); it; ++it) EXPECT_EQ(it.value(), 0.0);
  }
  for (int j = 0; j < w->outerSize(); ++j) EXPECT_EQ(w->coeff(j, j), 0.0);
  const int interior = 3 * width + 2;
  EXPECT_EQ(w->col(interior).nonZeros(), 12);

  // Values are exact: exp of the largest edge value on the segment, in double precision.
  EXPECT_DOUBLE_EQ(Entry(*w, width, 1, 3, 2, 3), std::exp(-0.2f / 0.1));
  EXPECT_DOUBLE_EQ(Entry(*w, width, 3, 3, 4, 3), std::exp(-1.0 / 0.1));  // an endpoint on the line
  EXPECT_DOUBLE_EQ(Entry(*w, width, 3, 3, 5, 3), std::exp(-1.0 / 0.1));  // crosses the line
  EXPECT_DOUBLE_EQ(Entry(*w, width, 5, 2, 7, 2), std::exp(-0.2f / 0.1));
  EXPECT_EQ(Entry(*w, width, 1, 1, 3, 3), 0.0);  // distance sqrt(8) > 2
}

TEST(SpectralAffinityTest, DiagonalContourCannotBeCrossedDiagonally) {
  // An 8-connected contour along x == y. The diagonal pair (k + 1, k) - (k, k + 1) passes
  // through the corner shared by (k, k) and (k + 1, k + 1), both on the contour.
  const int size = 8;
  cv::Mat e = Constant(size, size, 0.0f);
  for (int k = 0; k < size; ++k) e.at<float>(k, k) = 1.0f;
  const StatusOr<SparseMatrixD> w = InterveningContourAffinity(e, {});
  ASSERT_TRUE(w.ok());
  for (int k = 0; k + 1 < size; ++k) {
    EXPECT_DOUBLE_EQ(Entry(*w, size, k + 1, k, k, k + 1), std::exp(-1.0 / 0.1)) << "k " << k;
  }
  // Off the contour the diagonal links are free.
  EXPECT_DOUBLE_EQ(Entry(*w, size, 3, 0, 4, 1), 1.0);
}

TEST(SpectralAffinityTest, RejectsBadInput) {
  ExpectInvalid(InterveningContourAffinity(cv::Mat(), {}).status(), "edge_strength");
  ExpectInvalid(InterveningContourAffinity(cv::Mat(4, 4, CV_8UC1, cv::Scalar(0)), {}).status(),
                "edge_strength");
  ExpectInvalid(
      InterveningContourAffinity(cv::Mat(4, 4, CV_32FC3, cv::Scalar(0, 0, 0)), {}).status(),
      "edge_strength");
  cv::Mat above = Constant(4, 4, 0.5f);
  above.at<float>(2, 1) = 1.5f;
  ExpectInvalid(InterveningContourAffinity(above, {}).status(), "edge_strength");
  cv::Mat nan = Constant(4, 4, 0.5f);
  nan.at<float>(0, 3) = std::numeric_limits<float>::quiet_NaN();
  ExpectInvalid(InterveningContourAffinity(nan, {}).status(), "edge_strength");
  // Rounding-level excess, as a resize leaves, is accepted and clamped to 1.
  cv::Mat rounded = Constant(4, 4, 0.5f);
  rounded.at<float>(1, 1) = 1.0f + 1e-6f;
  const StatusOr<SparseMatrixD> clamped = InterveningContourAffinity(rounded, {});
  ASSERT_TRUE(clamped.ok()) << clamped.status().ToString();
  EXPECT_DOUBLE_EQ(clamped->coeff(4, 5), std::exp(-1.0 / 0.1));
  AffinityOptions options;
  options.radius = 0.5;
  ExpectInvalid(InterveningContourAffinity(Constant(4, 4, 0.f), options).status(), "radius");
  options = {};
  options.rho = 0.0;
  ExpectInvalid(InterveningContourAffinity(Constant(4, 4, 0.f), options).status(), "rho");
}

TEST(SpectralOrderTest, NestedDissectionIsAPermutation) {
  for (const auto& [width, height, radius] :
       std::vector<std::tuple<int, int, double>>{{1, 1, 1.0}, {1, 40, 1.5}, {37, 23, 1.5},
                                                  {160, 120, 1.5}, {30, 20, 3.0}}) {
    const StatusOr<std::vector<int>> order = GridNestedDissectionOrder(width, height, radius);
    ASSERT_TRUE(order.ok());
    std::vector<int> sorted = *order;
    std::sort(sorted.begin(), sorted.end());
    ASSERT_EQ(static_cast<int>(sorted.size()), width * height);
    for (int i = 0; i < width * height; ++i) ASSERT_EQ(sorted[i], i);
  }
  ExpectInvalid(GridNestedDissectionOrder(0, 5, 1.5).status(), "width");
  ExpectInvalid(GridNestedDissectionOrder(5, 5, 0.5).status(), "radius");
}

// ---------------------------------------------------------------------------------------------

// Index of the largest column mean of `image` over rows [y0, y1).
int PeakColumn(const cv::Mat& image, int y0, int y1) {
  int best = 0;
  double best_value = -1.0;
  for (int x = 0; x < image.cols; ++x) {
    double sum = 0.0;
    for (int y = y0; y < y1; ++y) sum += image.at<float>(y, x);
    if (sum > best_value) {
      best_value = sum;
      best = x;
    }
  }
  return best;
}

TEST(SpectralBoundariesTest, VerticalLineSplitsTheGraph) {
  const int width = 48, height = 36, line = 24;
  cv::Mat e = Constant(width, height, 0.0f);
  for (int y = 0; y < height; ++y) e.at<float>(y, line) = 1.0f;
  // radius 1.5: the line's own pixels carry the cut; radius 3: pairs also reach across it and
  // are cut by the segment rule.
  for (const double radius : {1.5, 3.0}) {
    SpectralOptions options;
    options.affinity.radius = radius;
    const StatusOr<SpectralBoundaries> result = ComputeSpectralBoundaries(e, options);
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    ASSERT_EQ(result->eigenvectors.size(), 17u);
    ASSERT_EQ(result->responses.size(), 8u);

    // The second eigenvector has one sign on each side (the line's neighbours excluded: they
    // are where it crosses zero).
    const cv::Mat& v2 = result->eigenvectors[1];
    const float left = v2.at<float>(0, 0);
    ASSERT_NE(left, 0.0f);
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        if (std::abs(x - line) <= 1) continue;
        const float v = v2.at<float>(y, x);
        EXPECT_EQ(v > 0, (x < line) == (left > 0))
            << "radius " << radius << " at " << x << ", " << y;
      }
    }

    // sPb peaks on the line, at the vertical orientation (o = 4: theta = pi/2), away from the
    // top and bottom rows where the borders add their own structure.
    const int vertical = 4;
    EXPECT_EQ(PeakColumn(result->responses[vertical], 4, height - 4), line) << "radius " << radius;
    for (int y = 4; y < height - 4; ++y) {
      const float on_line = result->responses[vertical].at<float>(y, line);
      for (int o = 0; o < 8; ++o) {
        if (o != vertical) {
          EXPECT_GT(on_line, result->responses[o].at<float>(y, line)) << o;
        }
      }
      // With the 1/sqrt(lambda) weights the near-zero lambda_2 of a cut graph dominates, and
      // its step is most of the largest possible response (0.85 here; the bound leaves room for
      // the other vectors, which step across the line less).
      EXPECT_GT(on_line, 0.3f) << "radius " << radius << " row " << y;
    }
  }
}

TEST(SpectralBoundariesTest, OrientationConvention) {
  // A horizontal line peaks at o = 0, a line along x + y = const (rising to the right on
  // screen) at o = 2 (theta = pi/4), one along x - y = const at o = 6, as in oriented_gradient.h.
  const int size = 40;
  struct Case {
    int want;
    bool (*on)(int x, int y);
  };
  const Case cases[] = {
      {0, [](int, int y) { return y == 20; }},
      {2, [](int x, int y) { return x + y == 40 || x + y == 39; }},
      {6, [](int x, int y) { return x - y == 0 || x - y == 1; }},
  };
  for (const Case& c : cases) {
    cv::Mat e = Constant(size, size, 0.0f);
    for (int y = 0; y < size; ++y) {
      for (int x = 0; x < size; ++x) e.at<float>(y, x) = c.on(x, y) ? 1.0f : 0.0f;
    }
    const StatusOr<SpectralBoundaries> result = ComputeSpectralBoundaries(e, {});
    ASSERT_TRUE(result.ok()) << result.status().ToString();
    // At the middle of the line, the orientation with the largest response.
    int x = 20, y = 20;
    if (c.want == 2) y = 19;
    int best = 0;
    for (int o = 1; o < 8; ++o) {
      if (result->responses[o].at<float>(y, x) > result->responses[best].at<float>(y, x)) best = o;
    }
    EXPECT_EQ(best, c.want);
  }
}

// A scene-like edge map: rectangle outlines of several strengths over weak noise.
cv::Mat SceneEdges(int width, int height, uint64_t seed) {
  Rng rng(seed);
  cv::Mat e(height, width, CV_32FC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) e.at<float>(y, x) = static_cast<float>(rng.Uniform(0.0, 0.1));
  }
  for (int r = 0; r < 6; ++r) {
    const int x0 = static_cast<int>(rng.UniformInt(width / 2));
    const int y0 = static_cast<int>(rng.UniformInt(height / 2));
    const int x1 = x0 + 4 + static_cast<int>(rng.UniformInt(width / 2 - 4));
    const int y1 = y0 + 4 + static_cast<int>(rng.UniformInt(height / 2 - 4));
    const float strength = static_cast<float>(rng.Uniform(0.3, 1.0));
    for (int x = x0; x <= x1; ++x) {
      e.at<float>(y0, x) = std::max(e.at<float>(y0, x), strength);
      e.at<float>(y1, x) = std::max(e.at<float>(y1, x), strength);
    }
    for (int y = y0; y <= y1; ++y) {
      e.at<float>(y, x0) = std::max(e.at<float>(y, x0), strength);
      e.at<float>(y, x1) = std::max(e.at<float>(y, x1), strength);
    }
  }
  return e;
}

TEST(SpectralBoundariesTest, OutputsAndRange) {
  const cv::Mat e = SceneEdges(64, 48, 4);
  SpectralOptions options;
  options.num_orientations = 6;
  const StatusOr<SpectralBoundaries> result = ComputeSpectralBoundaries(e, options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  ASSERT_EQ(result->responses.size(), 6u);
  ASSERT_EQ(result->eigenvalues.size(), 17u);
  ASSERT_EQ(result->eigenvectors.size(), 17u);
  EXPECT_NEAR(result->eigenvalues[0], 0.0, 1e-12);
  for (size_t k = 1; k < result->eigenvalues.size(); ++k) {
    EXPECT_LE(result->eigenvalues[k - 1], result->eigenvalues[k]);
  }
  EXPECT_LE(result->solver.max_residual, options.solver.tolerance);
  float largest = 0.0f;
  for (const cv::Mat& r : result->responses) {
    ASSERT_EQ(r.type(), CV_32FC1);
    ASSERT_EQ(r.size(), e.size());
    double lo, hi;
    cv::minMaxLoc(r, &lo, &hi);
    EXPECT_GE(lo, 0.0);
    EXPECT_LE(hi, 1.0);
    largest = std::max(largest, static_cast<float>(hi));
  }
  EXPECT_GT(largest, 0.1f);  // the outlines register
}

void ExpectSameBytes(const SpectralBoundaries& a, const SpectralBoundaries& b) {
  ASSERT_EQ(a.eigenvalues, b.eigenvalues);
  ASSERT_EQ(a.responses.size(), b.responses.size());
  ASSERT_EQ(a.eigenvectors.size(), b.eigenvectors.size());
  for (size_t o = 0; o < a.responses.size(); ++o) {
    ASSERT_TRUE(a.responses[o].isContinuous() && b.responses[o].isContinuous());
    ASSERT_EQ(a.responses[o].size(), b.responses[o].size());
    EXPECT_EQ(std::memcmp(a.responses[o].data, b.responses[o].data,
                          a.responses[o].total() * sizeof(float)),
              0)
        << "orientation " << o;
  }
  for (size_t k = 0; k < a.eigenvectors.size(); ++k) {
    ASSERT_EQ(a.eigenvectors[k].size(), b.eigenvectors[k].size());
    EXPECT_EQ(std::memcmp(a.eigenvectors[k].data, b.eigenvectors[k].data,
                          a.eigenvectors[k].total() * sizeof(float)),
              0)
        << "eigenvector " << k;
  }
  EXPECT_EQ(a.solver.residuals, b.solver.residuals);
  EXPECT_EQ(a.solver.iterations, b.solver.iterations);
}

TEST(SpectralBoundariesTest, Deterministic) {
  const cv::Mat e = SceneEdges(64, 48, 9);
  const StatusOr<SpectralBoundaries> a = ComputeSpectralBoundaries(e, {});
  const StatusOr<SpectralBoundaries> b = ComputeSpectralBoundaries(e, {});
  ASSERT_TRUE(a.ok() && b.ok());
  ExpectSameBytes(*a, *b);
}

TEST(SpectralBoundariesTest, KeptWorkspaceGivesTheSameBytes) {
  // Frames of one size (the factorisation's analysis is reused), then another size (it is
  // redone), then the first frame again: every result equals a fresh call's.
  const cv::Mat frames[] = {SceneEdges(64, 48, 9), SceneEdges(64, 48, 10), SceneEdges(50, 40, 11),
                            SceneEdges(64, 48, 9)};
  SpectralWorkspace workspace;
  SpectralBoundaries kept;
  for (const cv::Mat& frame : frames) {
    ASSERT_TRUE(ComputeSpectralBoundaries(frame, {}, workspace, &kept).ok());
    const StatusOr<SpectralBoundaries> fresh = ComputeSpectralBoundaries(frame, {});
    ASSERT_TRUE(fresh.ok());
    ExpectSameBytes(kept, *fresh);
  }
  // A moved-from workspace still works (it makes new buffers).
  SpectralWorkspace moved = std::move(workspace);
  EXPECT_TRUE(ComputeSpectralBoundaries(frames[0], {}, workspace, &kept).ok());
  EXPECT_TRUE(ComputeSpectralBoundaries(frames[0], {}, moved, &kept).ok());
  ExpectInvalid(ComputeSpectralBoundaries(frames[0], {}, moved, nullptr), "out");
}

TEST(SpectralBoundariesTest, SaturatedMapWithTinyRho) {
  // exp(-1 / 1e-3) underflows to 0: no pixel has an edge. The call stays cheap and valid.
  SpectralOptions options;
  options.affinity.rho = 1e-3;
  const StatusOr<SpectralBoundaries> result =
      ComputeSpectralBoundaries(Constant(160, 120, 1.0f), options);
  ASSERT_TRUE(result.ok()) << result.status().ToString();
  EXPECT_TRUE(result->solver.dense);
  for (const double lambda : result->eigenvalues) EXPECT_NEAR(lambda, 1.0, 1e-15);
  for (const cv::Mat& r : result->responses) {
    double lo, hi;
    cv::minMaxLoc(r, &lo, &hi);
    EXPECT_GE(lo, 0.0);
    EXPECT_LE(hi, 1.0);
  }
}

TEST(SpectralBoundariesTest, RejectsBadInput) {
  ExpectInvalid(ComputeSpectralBoundaries(cv::Mat(), {}).status(), "edge_strength");
  ExpectInvalid(ComputeSpectralBoundaries(cv::Mat(20, 20, CV_64FC1, cv::Scalar(0)), {}).status(),
                "edge_strength");
  cv::Mat negative = Constant(20, 20, 0.0f);
  negative.at<float>(3, 3) = -0.1f;
  ExpectInvalid(ComputeSpectralBoundaries(negative, {}).status(), "edge_strength");
  // 16 + 1 eigenvectors do not fit a 4 x 4 grid.
  ExpectInvalid(ComputeSpectralBoundaries(Constant(4, 4, 0.0f), {}).status(), "num_vectors");

  const auto with = [](auto change) {
    SpectralOptions options;
    change(options);
    return ComputeSpectralBoundaries(Constant(20, 20, 0.0f), options).status();
  };
  ExpectInvalid(with([](SpectralOptions& o) { o.num_vectors = 0; }), "num_vectors");
  ExpectInvalid(with([](SpectralOptions& o) { o.num_orientations = 0; }), "num_orientations");
  ExpectInvalid(with([](SpectralOptions& o) { o.derivative_sigma = 0.1; }), "derivative_sigma");
  ExpectInvalid(with([](SpectralOptions& o) { o.affinity.radius = 20.0; }), "affinity.radius");
  ExpectInvalid(with([](SpectralOptions& o) { o.affinity.rho = -1.0; }), "affinity.rho");
  ExpectInvalid(with([](SpectralOptions& o) { o.solver.tolerance = 0.0; }), "solver.tolerance");
  ExpectInvalid(with([](SpectralOptions& o) { o.solver.max_iterations = 0; }),
                "solver.max_iterations");
}

}  // namespace
}  // namespace hs
