// The global boundary cue sPb of gPb (Arbelaez, Maire, Fowlkes, Malik, "Contour Detection and
// Hierarchical Image Segmentation", PAMI 2011, section 3.2): boundaries read off the smallest
// eigenvectors of a pixel-affinity graph, which mark where a normalised cut would split the
// image. The input is a boundary-strength map E (the combined local cue mPb) on a coarse grid.
//
//  1. Affinity by intervening contour (InterveningContourAffinity): pixels i != j closer than
//     `radius` are joined with W_ij = exp(-max_{p on segment ij} E(p) / rho); all other pairs,
//     and the diagonal, are 0. "On the segment" means every pixel whose closed unit square the
//     straight segment between the two pixel centres touches (the segment's supercover,
//     endpoints included); a segment through a pixel corner takes all pixels at that corner, so
//     an 8-connected one-pixel-wide contour cannot be crossed diagonally. The pixel lists are
//     precomputed per offset. W is exactly symmetric (each pair is evaluated once).
//
//  2. Eigenvectors (SmallestGeneralizedEigenvectors): the `count` smallest solutions of
//     (D - W) v = lambda D v, D_ii = sum_j W_ij, through the symmetric normalised Laplacian
//     L_sym = I - D^-1/2 W D^-1/2 (same eigenvalues, v = D^-1/2 u).
//     Shift-invert block Lanczos: S = L_sym + shift * I (shift > 0 tiny: S is positive definite
//     and the wanted eigenvalues keep their relative gaps) is factored once by sparse Cholesky,
//     and a block Krylov space of S^-1 is built with full reorthogonalisation (a Gram-Schmidt
//     pass against the blocks the recurrence couples, one against the whole basis, and another
//     when that one cancelled more than half a vector), thick-restarted (Krylov-Schur) when the
//     basis is full, until every wanted Ritz pair's residual ||L_sym u - mu u|| (||u|| = 1) is
//     at most `tolerance`: estimated from the Krylov relation, then confirmed on the explicitly
//     formed vectors. Blocks find repeated eigenvalues (a flat region on a 4:3 grid has exact
//     pairs) and let each triangular solve serve several vectors; an eigenvalue repeated more
//     than block_size times may come back with fewer copies (a later eigenvalue in their place).
//     Known pairs are set aside: each connected component's D^1/2 1_C is an exact null vector
//     and is kept out of the Krylov space (as S^-1's eigenvalue 1 / shift it would swamp the
//     others in rounding), and a node without edges is its own eigenvector with eigenvalue 1
//     (the Krylov vectors are exactly 0 there). When the nodes with edges are fewer than
//     count + 4 * block_size, the problem is solved densely on those nodes instead.
//     Results: eigenvalues ascending (the Rayleigh quotients), the first 0 with v constant on a
//     connected graph (one 0 per component, ordered by their lowest node); v^T D v = 1; each
//     vector's largest-magnitude entry is positive (fixing the sign makes output reproducible).
//     Degree floor: a degree below 1e-12 times the largest degree (1 if no node has an edge) is
//     raised to that floor, in both D - W and D. Without it D - W and D would share a null
//     vector at a node without edges; with it that node has eigenvalue 1 and L_sym stays
//     positive semi-definite. (A node with a tiny nonzero degree is nearly decoupled, and its
//     entries v_i = u_i / sqrt(d_i) are correspondingly ill-determined.)
//     The factorisation is Eigen's SimplicialLLT (MPL2): at today's 160x120 grid it is faster
//     than SuiteSparse's CHOLMOD (make bench's comparison: one factorisation and 40 solves,
//     146 ms against 226 ms a frame); at 320x240 with gPb's radius CHOLMOD's supernodal
//     factorisation is 2.5x faster (5.1 s against 12.7 s), so a move to that size should switch
//     to it (on the design card; Debian's build has GPL modules, see the README). The
//     fill-reducing order is Eigen's AMD unless the caller gives one; on a grid,
//     GridNestedDissectionOrder's nested dissection with straight separators fills a little less
//     (647 k against 677 k factor entries at 160x120) and costs nothing to compute (Eigen's AMD:
//     ~20 ms, more than the numeric factorisation). The solves read the factor as runs of
//     consecutive rows (its dense separator blocks): a quarter less memory traffic than an index
//     per entry, and 1.5x faster.
//
//  3. Oriented gradients (ComputeSpectralBoundaries): eigenvectors 2..num_vectors + 1 (the
//     constant first one is skipped; gPb uses 16 of 17), each reshaped to the grid and rescaled
//     to [0, 1] by its own minimum and maximum as gPb does, are differentiated across each
//     orientation with a Gaussian derivative filter of `derivative_sigma` (steered exactly from
//     the x and y derivatives of an isotropic Gaussian; borders replicate), and
//         sPb_theta(p) = sum_k w_k |d/dn_theta v_k(p)| / (B * sum_k w_k),  w_k = 1 / sqrt(lambda_k)
//     where B is the largest response the discrete filter can give to any image with values in
//     [0, 1] (the sum of its positive taps, largest over the orientations used). So sPb is in
//     [0, 1] by construction, with no per-image maximum: 1 would mean every eigenvector steps
//     from its minimum to its maximum right at p, a uniform region gives ~0, and maps of
//     different images stay comparable. Eigenvalues below 1e-12 are taken as 1e-12 in the
//     weights (exactly separate components would otherwise get an infinite weight).
//
// Conventions. Images are CV_32FC1 grids, x right (columns), y down (rows); pixel (x, y) is node
// y * width + x. The edge map holds values in [0, 1]. Angles follow
// lib/boundary/oriented_gradient.h: theta is the orientation of the EDGE, counter-clockwise on
// screen from the +x axis, the edge running along (cos theta, -sin theta) in (x, y);
// orientation o of num_orientations has theta_o = o * pi / num_orientations, so o = 0 is a
// horizontal edge and o = num_orientations / 2 a vertical one (theta = pi/2). The derivative is
// taken along the edge's normal (sin theta, cos theta). Radii and sigmas are in grid pixels. All
// outputs have the input's size.
//
// Cost, one core of the project's VM, default options, with a kept SpectralWorkspace, on
// synthetic scene edge maps (25 random grey boxes and ellipses at 640x480, their Sobel
// magnitude area-resized to the grid), ms:
//                affinity  Laplacian  factorisation  Lanczos (solves + orth.)  gradients  total
//   160x120        0.8       1.3          16.5         32-40 (16-20 + 8-12)       3.4      55-63
//   213x160        1.5       2.4          37.5         61-95 (31-43 + 17-31)      6.2     110-145
//   320x240        3.4       5.8           124        169-198 (87-101 + 50-62)   13.8     320-350
// (18-24 block steps of 2.) The symbolic analysis of the factorisation, redone only when the
// grid size or radius changes, adds 2.5 / 4 / 16 ms. Without a kept workspace each call also
// first-touches its buffers (~35 MB at 160x120): +45 ms at 160x120 (up to +100 ms when the
// machine is busy), ~+400 ms at 320x240.
// The factorisation is what limits the radius: a separator of a radius-r graph is r pixels
// wide, and at 160x120 the factor takes 45 M multiply-adds at radius 1.5, 300 M at radius 2
// and 940 M at radius 3 (whole call 55 / 167 / 420 ms). The 17 wanted eigenvalues of such a
// graph are 1e-6 to 1e-3 (the first 0).
//
// Determinism: no threads, a seeded start block; the same input and options give bit-identical
// output, with or without a kept workspace. Thread-safety: every function is reentrant and safe
// to call concurrently, as long as no SpectralWorkspace or output is shared between concurrent
// calls.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <opencv2/core.hpp>

#include "lib/core/status.h"

namespace hs {

struct AffinityOptions {
  // Pixels closer than this (Euclidean distance between centres, <=) are joined. Grid pixels,
  // in [1, 8]. Default 1.5: the 8-neighbourhood. gPb's radius 5 at full resolution (481x321)
  // is about 1% of the image width, which is 1.6 pixels of a 160x120 grid; and the
  // factorisation's cost climbs steeply with the radius (see the cost note above).
  double radius = 1.5;
  // Contour scale of W = exp(-max E / rho). Unitless (E's units), in (0, 100]. Default 0.1, as
  // gPb: a full-strength contour (E = 1) cuts a link to exp(-10) = 4.5e-5.
  double rho = 0.1;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

// The intervening-contour affinity W of `edge_strength` (CV_32FC1, non-empty, every value finite
// and in [0, 1]; values up to 1e-5 outside, as resampling rounding leaves, are clamped): n x n,
// n = rows * cols, column-major, compressed, sorted, exactly symmetric, no diagonal entries.
// InvalidArgument on a bad image or options.
StatusOr<Eigen::SparseMatrix<double>> InterveningContourAffinity(
    const cv::Mat& edge_strength, const AffinityOptions& options = {});

// A nested-dissection elimination order for a width x height grid graph whose edges join pixels
// within Euclidean distance `radius` (so no edge spans more than floor(radius) rows or columns):
// node indices y * width + x in the order to eliminate them (the order's k-th entry is the node
// eliminated k-th). Each region is split across its longer side by a separator floor(radius)
// pixels wide, the two halves ordered first, recursively, down to regions of at most 16 nodes.
// InvalidArgument when width or height is below 1 or radius outside [1, 8].
StatusOr<std::vector<int>> GridNestedDissectionOrder(int width, int height, double radius);

struct EigenSolverOptions {
  // Stop when every wanted pair has ||L_sym u - mu u|| <= tolerance, ||u|| = 1 (L_sym's
  // eigenvalues lie in [0, 2]). Unitless, in [1e-13, 1e-1]. Default 1e-6: a vector's error is
  // about residual / gap, and the wanted eigenvalues of a 160x120 image graph (1e-6 to 1e-3)
  // are mostly 1e-5 or more apart; pairs closer than that get mixed, but their sPb weights
  // 1 / sqrt(lambda) are nearly equal. Each factor 100 tighter costs ~2-3 more block steps
  // (~10% of the solve).
  double tolerance = 1e-6;
  // Most block Lanczos steps (each applies the factored inverse to one block). Reaching it is
  // an Internal error. Count, >= 1. Default 200 (a 160x120 image graph needs ~20).
  int max_iterations = 200;
  // Vectors per block. Count, in [1, 16]. Default 2. A block solve streams the factor once, so
  // larger blocks cost less per vector, but a block Krylov space needs more vectors for the same
  // accuracy and more reorthogonalisation: at 160x120, 18-21 steps of 2 (36-42 solves) beat
  // 14 steps of 4 (56) by ~25%. 1 is as fast but finds only one vector of a repeated pair.
  int block_size = 2;
  // Krylov basis vectors held before a thick restart; raised to count + 4 * block_size when
  // smaller (a restart that keeps little more than the wanted vectors stalls), capped at the
  // node count. Count, in [1, 1024]. Default 48: a 160x120 image graph converges within it,
  // without restarting; reorthogonalisation grows with the square of the basis size.
  int max_basis_size = 48;
  // L_sym + shift * I is factored (the shift-invert pole is -shift). Unitless, in (0, 1e-2].
  // Default 1e-8: well below the wanted eigenvalues (>= ~1e-7 even for half the image walled
  // off by a full-strength contour at rho = 0.1), so their relative gaps are unchanged, and well
  // above the factorisation's rounding (~1e-13), so the factor is safely positive definite.
  double shift = 1e-8;
  // Seed of the start block (standard normal entries from hs::Rng). Default 1.
  uint64_t seed = 1;

  // OK, or InvalidArgument naming the first field out of range.
  Status Check() const;
};

struct EigenSolverSummary {
  // ||L_sym u_k - lambda_k u_k|| of each returned pair, recomputed from the returned vectors;
  // ascending eigenvalue order.
  std::vector<double> residuals;
  double max_residual = 0.0;
  int iterations = 0;            // block Lanczos steps (0 when solved densely)
  int restarts = 0;              // thick restarts
  int operator_applications = 0; // single-vector applications of the inverse
  int basis_size = 0;            // Krylov basis capacity used
  int block_size = 0;
  int64_t factor_nonzeros = 0;   // entries of the Cholesky factor (0 when solved densely)
  int null_vectors = 0;          // returned pairs set aside as exact null vectors (see above)
  bool dense = false;            // true when the graph was small enough to solve densely
};

struct GeneralizedEigenResult {
  Eigen::VectorXd eigenvalues;   // count, ascending; the Rayleigh quotients of the vectors
  Eigen::MatrixXd eigenvectors;  // n x count; column k solves (D - W) v = lambda_k D v, v^T D v = 1
  EigenSolverSummary summary;
};

// The `count` smallest generalized eigenpairs of (D - W, D), D = diag(row sums of w) with the
// isolated-node floor described above. `w`: square, symmetric (exactly), entries finite and
// >= 0 (diagonal entries are self-loops: they add to D and to W alike). `elimination_order`:
// empty (AMD) or a permutation of 0..n-1 giving the node eliminated k-th at k.
// Errors: InvalidArgument naming w, count (in [1, n]), elimination_order or the option field;
// Internal when the factorisation fails or the iteration does not converge in max_iterations.
StatusOr<GeneralizedEigenResult> SmallestGeneralizedEigenvectors(
    const Eigen::SparseMatrix<double>& w, int count, const EigenSolverOptions& options = {},
    std::span<const int> elimination_order = {});

struct SpectralOptions {
  // Non-constant eigenvectors used; num_vectors + 1 are computed (the first, constant one is
  // skipped). Count, in [1, 128]. Default 16, as gPb (17 computed).
  int num_vectors = 16;
  // Orientations over [0, pi), theta_o = o * pi / num_orientations. Count, in [1, 32]. Default 8.
  int num_orientations = 8;
  // Standard deviation of the Gaussian whose derivatives differentiate the eigenvectors; taps
  // reach ceil(3 sigma). Grid pixels, in [0.5, 8]. Default 1, gPb's value (there on the
  // full-size eigenvectors, which are smooth at that scale as these are on the grid).
  double derivative_sigma = 1.0;
  AffinityOptions affinity;
  EigenSolverOptions solver;

  // OK, or InvalidArgument naming the first field out of range ("affinity.rho: ...").
  Status Check() const;
};

struct SpectralBoundaries {
  // responses[o]: sPb at theta_o, CV_32FC1 of the input size, in [0, 1].
  std::vector<cv::Mat> responses;
  // All num_vectors + 1 computed eigenpairs, ascending, the first (skipped) one included:
  // eigenvectors[k] is v_k reshaped to the grid (CV_32FC1, v^T D v = 1).
  std::vector<double> eigenvalues;
  std::vector<cv::Mat> eigenvectors;
  EigenSolverSummary solver;
};

// Buffers ComputeSpectralBoundaries keeps between calls: the affinity, the elimination order and
// the symbolic factorisation (reused while the grid size and radius stay the same), the
// factor, the Krylov basis and the gradient images. With one kept across frames, a call
// allocates almost nothing after the first: first touches of fresh memory cost ~11 us per
// 4 KiB page on the project's VM, ~45 ms per call at 160x120, nearly as much as the work.
// Not thread-safe: one workspace per thread.
class SpectralWorkspace {
 public:
  SpectralWorkspace();
  ~SpectralWorkspace();
  SpectralWorkspace(SpectralWorkspace&&) noexcept;
  SpectralWorkspace& operator=(SpectralWorkspace&&) noexcept;

  struct Buffers;  // defined in the .cc

 private:
  friend Status ComputeSpectralBoundaries(const cv::Mat&, const SpectralOptions&,
                                          SpectralWorkspace&, SpectralBoundaries*);
  std::unique_ptr<Buffers> buffers_;
};

// sPb of `edge_strength` (CV_32FC1, non-empty, finite, in [0, 1] as for
// InterveningContourAffinity, at least num_vectors + 1 pixels), with GridNestedDissectionOrder's
// elimination order. Errors: InvalidArgument naming edge_strength or the option field; Internal
// from the eigen-solver.
StatusOr<SpectralBoundaries> ComputeSpectralBoundaries(const cv::Mat& edge_strength,
                                                       const SpectralOptions& options = {});

// The same into `out`, reusing `workspace` and out's images: an image of out that already has
// the right size and type is overwritten in place (cv::Mat::create), so clone any that must
// outlive the next call. The result is bit-identical to the other overload's. On error `out` is
// left unspecified.
Status ComputeSpectralBoundaries(const cv::Mat& edge_strength, const SpectralOptions& options,
                                 SpectralWorkspace& workspace, SpectralBoundaries* out);

}  // namespace hs
