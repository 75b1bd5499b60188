// hs_bench_cholesky: SuiteSparse CHOLMOD against Eigen's SimplicialLLT (what
// lib/boundary/spectral.cc factors with) on the spectral cue's matrix S = L_sym + shift * I of
// the intervening-contour affinity (lib/boundary/spectral.h), for synthetic nyu-like frames:
//   - 160x120 at radius 1.5: today's pipeline (boundaries.downsample 2, spectral_downsample 2,
//     AffinityOptions' default radius);
//   - 320x240 at radius 3.3: spectral_downsample 1 with gPb's own radius (5 px at 481x321, about
//     1% of the image width, as spectral.h says), the size MEASURED.md's peer works at.
// The edge map is the frame's grey Sobel magnitude, area-resized to the grid (the factor's cost
// depends only on the sparsity pattern, which the grid and radius fix; the values only decide
// how well conditioned S is). Degrees have spectral.cc's floor; shift = 1e-8 as its default.
//
// Timed per case (median of --reps runs, one thread; run.sh pins the process to one core and sets
// OPENBLAS_NUM_THREADS=1 so CHOLMOD's supernodal BLAS stays on it):
//   Eigen   SimplicialLLT (upper, natural ordering) on S permuted by GridNestedDissectionOrder,
//           exactly the pipeline's call: symbolic analysis, numeric factorisation, and 40
//           single-vector solves (a 160x120 Lanczos run applies the inverse ~36-42 times; the
//           pipeline's own triangular solves read the factor by row runs, ~1.5x faster than
//           Eigen's, so the Eigen solve figure is an upper bound for the pipeline's);
//   CHOLMOD the same matrix, supernodal LL', with the same nested-dissection order (given) and
//           with CHOLMOD's own choice (AMD / METIS / NESDIS, the best fill of its default
//           methods); 20 solves of 2 right-hand sides (the Lanczos block size).
// Check: each solution's relative residual ||S x - b|| / ||b||, and the two solutions'
// relative difference. Prints one JSON object on stdout.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <cholmod.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "bench/bench_frames.h"
#include "lib/boundary/spectral.h"

namespace hs {
namespace {

using Clock = std::chrono::steady_clock;
using SparseMatrixD = Eigen::SparseMatrix<double>;
double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

// Upper triangle of S = I - D^-1/2 W D^-1/2 + shift I in the elimination order
// (new index of node order[k] is k).
SparseMatrixD ShiftedLaplacianUpper(const SparseMatrixD& w, const std::vector<int>& order,
                                    double shift) {
  const int n = static_cast<int>(w.rows());
  Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
  for (int j = 0; j < n; ++j)
    for (SparseMatrixD::InnerIterator it(w, j); it; ++it) d[it.row()] += it.value();
  const double floor = 1e-12 * std::max(d.maxCoeff(), 0.0) + (d.maxCoeff() > 0 ? 0.0 : 1e-12);
  for (int i = 0; i < n; ++i) d[i] = std::max(d[i], floor);
  std::vector<int> new_of(n);
  for (int k = 0; k < n; ++k) new_of[order[k]] = k;
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(w.nonZeros() / 2 + n);
  for (int i = 0; i < n; ++i) t.emplace_back(i, i, 1.0 + shift);
  for (int j = 0; j < n; ++j)
    for (SparseMatrixD::InnerIterator it(w, j); it; ++it) {
      const int a = new_of[it.row()], b = new_of[j];
      if (a < b) t.emplace_back(a, b, -it.value() / std::sqrt(d[it.row()] * d[j]));
    }
  SparseMatrixD s(n, n);
  s.setFromTriplets(t.begin(), t.end());
  s.makeCompressed();
  return s;
}

struct CaseResult {
  std::string name;
  int width = 0, height = 0, frames = 0;
  double radius = 0;
  int64_t n = 0, matrix_nonzeros = 0;
  std::vector<double> eigen_analyze, eigen_factor, eigen_solve, cm_given_analyze, cm_given_factor,
      cm_given_solve, cm_auto_analyze, cm_auto_factor, cm_auto_solve;
  double eigen_nonzeros = 0, cm_given_nonzeros = 0, cm_auto_nonzeros = 0;
  double cm_given_flops = 0, cm_auto_flops = 0;
  std::string cm_auto_ordering;
  double max_residual = 0, max_solution_difference = 0;
};

constexpr int kEigenSolves = 40, kBlock = 2;

const char* OrderingName(int o) {
  switch (o) {
    case CHOLMOD_NATURAL: return "natural";
    case CHOLMOD_GIVEN: return "given";
    case CHOLMOD_AMD: return "AMD";
    case CHOLMOD_METIS: return "METIS";
    case CHOLMOD_NESDIS: return "NESDIS";
    case CHOLMOD_COLAMD: return "COLAMD";
    case CHOLMOD_POSTORDERED: return "postordered";
  }
  return "?";
}

// CHOLMOD on `s` (upper, already in the elimination order): given = natural ordering of the
// permuted matrix (the same order as Eigen's); otherwise CHOLMOD's default methods.
bool RunCholmod(const SparseMatrixD& s, bool given, const Eigen::MatrixXd& b, double* analyze_ms,
                double* factor_ms, double* solve_ms, double* nnz, double* flops,
                std::string* ordering, Eigen::MatrixXd* x) {
  cholmod_common c;
  cholmod_start(&c);
  c.supernodal = CHOLMOD_SUPERNODAL;
  if (given) {
    c.nmethods = 1;
    c.method[0].ordering = CHOLMOD_NATURAL;  // S is already in the nested-dissection order
  }
  const int n = static_cast<int>(s.rows());
  cholmod_sparse a{};
  a.nrow = a.ncol = n;
  a.nzmax = s.nonZeros();
  a.p = const_cast<int*>(s.outerIndexPtr());
  a.i = const_cast<int*>(s.innerIndexPtr());
  a.x = const_cast<double*>(s.valuePtr());
  a.stype = 1;  // upper triangle stored
  a.itype = CHOLMOD_INT;
  a.xtype = CHOLMOD_REAL;
  a.dtype = CHOLMOD_DOUBLE;
  a.sorted = 1;
  a.packed = 1;
  auto t0 = Clock::now();
  cholmod_factor* l = cholmod_analyze(&a, &c);
  *analyze_ms = MsSince(t0);
  if (!l) return cholmod_finish(&c), false;
  t0 = Clock::now();
  const int ok = cholmod_factorize(&a, l, &c);
  *factor_ms = MsSince(t0);
  if (!ok || c.status != CHOLMOD_OK) return cholmod_free_factor(&l, &c), cholmod_finish(&c), false;
  *nnz = c.lnz;
  *flops = c.fl;
  *ordering = OrderingName(l->ordering);
  cholmod_dense* rhs = cholmod_allocate_dense(n, kBlock, n, CHOLMOD_REAL, &c);
  double* r = static_cast<double*>(rhs->x);
  t0 = Clock::now();
  cholmod_dense* sol = nullptr;
  for (int k = 0; k < kEigenSolves / kBlock; ++k) {
    for (int j = 0; j < kBlock; ++j)
      for (int i = 0; i < n; ++i) r[i + static_cast<size_t>(j) * n] = b(i, j);
    if (sol) cholmod_free_dense(&sol, &c);
    sol = cholmod_solve(CHOLMOD_A, l, rhs, &c);
  }
  *solve_ms = MsSince(t0);
  x->resize(n, kBlock);
  const double* xs = static_cast<double*>(sol->x);
  for (int j = 0; j < kBlock; ++j)
    for (int i = 0; i < n; ++i) (*x)(i, j) = xs[i + static_cast<size_t>(j) * n];
  cholmod_free_dense(&sol, &c);
  cholmod_free_dense(&rhs, &c);
  cholmod_free_factor(&l, &c);
  cholmod_finish(&c);
  return true;
}

// ||S x - b|| / ||b|| with S given by its upper triangle.
double Residual(const SparseMatrixD& upper, const Eigen::MatrixXd& x, const Eigen::MatrixXd& b) {
  const Eigen::MatrixXd sx = upper.selfadjointView<Eigen::Upper>() * x;
  return (sx - b).norm() / b.norm();
}

bool RunCase(CaseResult* r, int frames, int reps) {
  const AffinityOptions affinity{r->radius, 0.1};
  auto order = GridNestedDissectionOrder(r->width, r->height, r->radius);
  if (!order.ok()) return std::fprintf(stderr, "%s\n", order.status().ToString().c_str()), false;
  for (int f = 1; f <= frames; ++f) {
    auto frame = bench::MakeWorkingFrame(f, /*with_gpb=*/false);
    if (!frame.ok()) return std::fprintf(stderr, "%s\n", frame.status().ToString().c_str()), false;
    cv::Mat edges;
    cv::resize(frame->grey_edges, edges, cv::Size(r->width, r->height), 0, 0, cv::INTER_AREA);
    auto w = InterveningContourAffinity(edges, affinity);
    if (!w.ok()) return std::fprintf(stderr, "%s\n", w.status().ToString().c_str()), false;
    const SparseMatrixD s = ShiftedLaplacianUpper(*w, *order, 1e-8);
    r->n = s.rows();
    r->matrix_nonzeros = s.nonZeros();
    Eigen::MatrixXd b = Eigen::MatrixXd::Random(s.rows(), kBlock);
    for (int rep = 0; rep < reps; ++rep) {
      Eigen::SimplicialLLT<SparseMatrixD, Eigen::Upper, Eigen::NaturalOrdering<int>> llt;
      auto t0 = Clock::now();
      llt.analyzePattern(s);
      r->eigen_analyze.push_back(MsSince(t0));
      t0 = Clock::now();
      llt.factorize(s);
      r->eigen_factor.push_back(MsSince(t0));
      if (llt.info() != Eigen::Success) return std::fprintf(stderr, "Eigen factorisation failed\n"), false;
      r->eigen_nonzeros = static_cast<double>(llt.matrixL().nestedExpression().nonZeros());
      Eigen::MatrixXd x_eigen(s.rows(), kBlock);
      t0 = Clock::now();
      for (int k = 0; k < kEigenSolves; ++k) x_eigen.col(k % kBlock) = llt.solve(b.col(k % kBlock));
      r->eigen_solve.push_back(MsSince(t0));
      double a = 0, fa = 0, so = 0;
      Eigen::MatrixXd x_given, x_auto;
      if (!RunCholmod(s, true, b, &a, &fa, &so, &r->cm_given_nonzeros, &r->cm_given_flops,
                      &r->cm_auto_ordering, &x_given))
        return std::fprintf(stderr, "CHOLMOD (given order) failed\n"), false;
      r->cm_given_analyze.push_back(a), r->cm_given_factor.push_back(fa), r->cm_given_solve.push_back(so);
      if (!RunCholmod(s, false, b, &a, &fa, &so, &r->cm_auto_nonzeros, &r->cm_auto_flops,
                      &r->cm_auto_ordering, &x_auto))
        return std::fprintf(stderr, "CHOLMOD (own order) failed\n"), false;
      r->cm_auto_analyze.push_back(a), r->cm_auto_factor.push_back(fa), r->cm_auto_solve.push_back(so);
      r->max_residual = std::max({r->max_residual, Residual(s, x_eigen, b), Residual(s, x_given, b),
                                  Residual(s, x_auto, b)});
      r->max_solution_difference =
          std::max({r->max_solution_difference, (x_given - x_eigen).norm() / x_eigen.norm(),
                    (x_auto - x_eigen).norm() / x_eigen.norm()});
    }
    std::fprintf(stderr, "hs_bench_cholesky: %s frame %d done\n", r->name.c_str(), f);
  }
  r->frames = frames;
  return true;
}

nlohmann::ordered_json ToJson(const CaseResult& r) {
  auto per_vector = [](const std::vector<double>& v) { return Median(v) / kEigenSolves; };
  return {{"case", r.name},
          {"grid", std::to_string(r.width) + "x" + std::to_string(r.height)},
          {"radius", r.radius},
          {"frames", r.frames},
          {"nodes", r.n},
          {"matrix_upper_nonzeros", r.matrix_nonzeros},
          {"eigen", {{"analyze_ms", Median(r.eigen_analyze)},
                     {"factor_ms", Median(r.eigen_factor)},
                     {"solve_ms_per_vector", per_vector(r.eigen_solve)},
                     {"factor_nonzeros", r.eigen_nonzeros}}},
          {"cholmod_same_order", {{"analyze_ms", Median(r.cm_given_analyze)},
                                  {"factor_ms", Median(r.cm_given_factor)},
                                  {"solve_ms_per_vector", per_vector(r.cm_given_solve)},
                                  {"factor_nonzeros", r.cm_given_nonzeros},
                                  {"flops", r.cm_given_flops}}},
          {"cholmod_own_order", {{"ordering", r.cm_auto_ordering},
                                 {"analyze_ms", Median(r.cm_auto_analyze)},
                                 {"factor_ms", Median(r.cm_auto_factor)},
                                 {"solve_ms_per_vector", per_vector(r.cm_auto_solve)},
                                 {"factor_nonzeros", r.cm_auto_nonzeros},
                                 {"flops", r.cm_auto_flops}}},
          {"max_relative_residual", r.max_residual},
          {"max_solution_difference", r.max_solution_difference}};
}

int Main(int argc, char** argv) {
  int frames = 2, reps = 3, big_reps = 1;
  bool big = true;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    if (flag == "--frames") frames = std::atoi(argv[i + 1]);
    else if (flag == "--reps") reps = std::atoi(argv[i + 1]);
    else if (flag == "--big-reps") big_reps = std::atoi(argv[i + 1]);
    else if (flag == "--big") big = std::atoi(argv[i + 1]) != 0;
    else {
      std::fprintf(stderr, "hs_bench_cholesky: unknown flag %s (--frames --reps --big-reps --big 0|1)\n", argv[i]);
      return 2;
    }
  }
  std::vector<CaseResult> cases;
  const auto add_case = [&cases](std::string name, int width, int height, double radius) {
    CaseResult c;
    c.name = std::move(name);
    c.width = width;
    c.height = height;
    c.radius = radius;
    cases.push_back(std::move(c));
  };
  add_case("today: spectral grid 160x120, radius 1.5", 160, 120, 1.5);
  if (big) {
    add_case("320x240 with gPb's radius (3.3 px)", 320, 240, 3.3);
  }
  nlohmann::ordered_json out = {{"rows", nlohmann::ordered_json::array()}};
  for (size_t i = 0; i < cases.size(); ++i) {
    if (!RunCase(&cases[i], frames, i == 0 ? reps : big_reps)) return 1;
    out["rows"].push_back(ToJson(cases[i]));
  }
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

}  // namespace
}  // namespace hs

int main(int argc, char** argv) { return hs::Main(argc, argv); }
