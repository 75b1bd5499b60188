// Back-projection and windowed-PCA normals. See point_cloud.h.
// Thread-safety: reentrant; every buffer is local to the call.
#include "lib/geometry/point_cloud.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>
#include <string>

#include <Eigen/Eigenvalues>

namespace hs {

Status ValidateIntrinsics(const Intrinsics& k) {
  if (!(std::isfinite(k.fx) && k.fx > 0.0) || !(std::isfinite(k.fy) && k.fy > 0.0)) {
    return Status::InvalidArgument("intrinsics: focal lengths must be finite and > 0 (fx " +
                                   std::to_string(k.fx) + ", fy " + std::to_string(k.fy) + ")");
  }
  if (!std::isfinite(k.cx) || !std::isfinite(k.cy)) {
    return Status::InvalidArgument("intrinsics: principal point is not finite");
  }
  if (k.width <= 0 || k.height <= 0) {
    return Status::InvalidArgument("intrinsics: size " + std::to_string(k.width) + "x" +
                                   std::to_string(k.height) + " is not positive");
  }
  return Status::OK();
}

Status ValidateDepthImage(const DepthImage& depth, const Intrinsics& intrinsics) {
  HS_RETURN_IF_ERROR(ValidateIntrinsics(intrinsics));
  if (depth.width != intrinsics.width || depth.height != intrinsics.height) {
    return Status::InvalidArgument("depth: image is " + std::to_string(depth.width) + "x" +
                                   std::to_string(depth.height) + " but the intrinsics are for " +
                                   std::to_string(intrinsics.width) + "x" +
                                   std::to_string(intrinsics.height));
  }
  const size_t expected = static_cast<size_t>(depth.width) * static_cast<size_t>(depth.height);
  if (depth.depth.size() != expected) {
    return Status::InvalidArgument("depth: " + std::to_string(depth.depth.size()) +
                                   " samples for a " + std::to_string(depth.width) + "x" +
                                   std::to_string(depth.height) + " image");
  }
  return Status::OK();
}

StatusOr<PointCloud> BackProject(const DepthImage& depth, const Intrinsics& intrinsics,
                                 int stride) {
  HS_RETURN_IF_ERROR(ValidateDepthImage(depth, intrinsics));
  if (stride < 1) {
    return Status::InvalidArgument("BackProject: stride " + std::to_string(stride) + " < 1");
  }
  PointCloud cloud;
  const size_t cap = static_cast<size_t>((depth.width + stride - 1) / stride) *
                     static_cast<size_t>((depth.height + stride - 1) / stride);
  cloud.points.reserve(cap);
  cloud.pixels.reserve(cap);
  for (int v = 0; v < depth.height; v += stride) {
    for (int u = 0; u < depth.width; u += stride) {
      const float z = depth.At(u, v);
      if (!IsValidDepth(z)) continue;
      cloud.points.push_back(BackProjectPixel(intrinsics, u, v, z));
      cloud.pixels.emplace_back(u, v);
    }
  }
  return cloud;
}

Status NormalOptions::Check() const {
  auto bad = [](const char* field, const char* range) {
    return Status::InvalidArgument(std::string("NormalOptions.") + field + " must be " + range);
  };
  if (stride < 1) return bad("stride", ">= 1");
  if (!(window_radius_m > 0.0 && std::isfinite(window_radius_m))) {
    return bad("window_radius_m", "finite and > 0");
  }
  if (min_window_radius_px < 1 || max_window_radius_px < min_window_radius_px) {
    return bad("min_window_radius_px/max_window_radius_px", "1 <= min <= max");
  }
  if (window_half_samples < 1 || window_half_samples > 16) {
    return bad("window_half_samples", "in [1, 16]");
  }
  if (!(max_incidence_deg > 0.0 && max_incidence_deg < 90.0)) {
    return bad("max_incidence_deg", "in (0, 90)");
  }
  if (!(depth_noise_coeff >= 0.0 && std::isfinite(depth_noise_coeff))) {
    return bad("depth_noise_coeff", "finite and >= 0");
  }
  if (min_window_points < 3) return bad("min_window_points", ">= 3");
  if (!(max_curvature > 0.0 && max_curvature <= 1.0 / 3.0)) {
    return bad("max_curvature", "in (0, 1/3]");
  }
  return Status::OK();
}

namespace {

// One lattice offset of the normal window and the lattice neighbours one step nearer the centre
// it may join through (-1 = none). Offsets are listed by increasing L1 norm, so every such
// neighbour is decided before the offset itself.
struct LatticeOffset {
  int i = 0, j = 0;  // lattice units along u and v
  int slot = 0;      // (j + h) * side + (i + h)
  int via[3] = {-1, -1, -1};
};

std::vector<LatticeOffset> MakeLattice(int h) {
  const int side = 2 * h + 1;
  auto slot = [h, side](int i, int j) { return (j + h) * side + (i + h); };
  auto sgn = [](int x) { return (x > 0) - (x < 0); };
  std::vector<LatticeOffset> out;
  for (int j = -h; j <= h; ++j) {
    for (int i = -h; i <= h; ++i) {
      LatticeOffset o;
      o.i = i;
      o.j = j;
      o.slot = slot(i, j);
      int n = 0;
      if (i != 0 && j != 0) o.via[n++] = slot(i - sgn(i), j - sgn(j));
      if (i != 0) o.via[n++] = slot(i - sgn(i), j);
      if (j != 0) o.via[n++] = slot(i, j - sgn(j));
      out.push_back(o);
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const LatticeOffset& a, const LatticeOffset& b) {
    return std::abs(a.i) + std::abs(a.j) < std::abs(b.i) + std::abs(b.j);
  });
  return out;  // out[0] is the centre
}

}  // namespace

StatusOr<OrientedPointCloud> ComputeOrientedPoints(const DepthImage& depth,
                                                   const Intrinsics& intrinsics,
                                                   const NormalOptions& options) {
  HS_RETURN_IF_ERROR(ValidateDepthImage(depth, intrinsics));
  HS_RETURN_IF_ERROR(options.Check());
  const int w = depth.width;
  const int h = depth.height;

  // Per-column and per-row ray slopes, so a window sample costs two multiplies.
  std::vector<double> ray_x(static_cast<size_t>(w));
  std::vector<double> ray_y(static_cast<size_t>(h));
  for (int u = 0; u < w; ++u) ray_x[static_cast<size_t>(u)] = (u - intrinsics.cx) / intrinsics.fx;
  for (int v = 0; v < h; ++v) ray_y[static_cast<size_t>(v)] = (v - intrinsics.cy) / intrinsics.fy;

  OrientedPointCloud out;
  for (const float z : depth.depth) out.num_valid_pixels += IsValidDepth(z) ? 1 : 0;

  const int stride = options.stride;
  const int half = options.window_half_samples;
  const std::vector<LatticeOffset> lattice = MakeLattice(half);
  const double slope_per_px =
      std::tan(options.max_incidence_deg * std::numbers::pi / 180.0) / intrinsics.fx;
  const double noise_allowance = 2.0 * std::sqrt(2.0) * options.depth_noise_coeff;
  const size_t cap = static_cast<size_t>((w + stride - 1) / stride) *
                     static_cast<size_t>((h + stride - 1) / stride);
  out.all.points.reserve(cap);
  out.all.pixels.reserve(cap);
  out.points.reserve(cap);
  out.normals.reserve(cap);
  out.pixels.reserve(cap);

  std::vector<double> lattice_z(lattice.size(), 0.0);  // 0 = not joined
  for (int v = 0; v < h; v += stride) {
    for (int u = 0; u < w; u += stride) {
      const float zc_f = depth.At(u, v);
      if (!IsValidDepth(zc_f)) continue;
      const double zc = zc_f;
      const Eigen::Vector3d pc(ray_x[static_cast<size_t>(u)] * zc,
                               ray_y[static_cast<size_t>(v)] * zc, zc);
      out.all.points.push_back(pc);
      out.all.pixels.emplace_back(u, v);

      const double radius_px = std::clamp(options.window_radius_m * intrinsics.fx * zc,
                                          static_cast<double>(options.min_window_radius_px),
                                          static_cast<double>(options.max_window_radius_px));
      const int step = std::max(1, static_cast<int>(std::lround(radius_px / half)));

      // Scatter about the centre point (not the mean) accumulated in one pass; the mean is
      // subtracted afterwards. Centring on pc keeps the sums small, so no cancellation. The six
      // distinct second moments are summed by hand: this loop is most of the estimator's time.
      int n = 1;  // the centre, at d = 0
      double sx = 0, sy = 0, sz = 0, sxx = 0, sxy = 0, sxz = 0, syy = 0, syz = 0, szz = 0;
      lattice_z[static_cast<size_t>(lattice[0].slot)] = zc;
      for (size_t k = 1; k < lattice.size(); ++k) {
        const LatticeOffset& o = lattice[k];
        double& zk = lattice_z[static_cast<size_t>(o.slot)];
        zk = 0.0;
        const int uu = u + o.i * step;
        const int vv = v + o.j * step;
        if (uu < 0 || uu >= w || vv < 0 || vv >= h) continue;
        const float zq_f = depth.At(uu, vv);
        if (!IsValidDepth(zq_f)) continue;
        const double zq = zq_f;
        bool joined = false;
        for (const int via : o.via) {
          if (via < 0) break;
          const double zp = lattice_z[static_cast<size_t>(via)];
          if (zp > 0.0 &&
              std::abs(zq - zp) <= zp * slope_per_px * step + noise_allowance * zp * zp) {
            joined = true;
            break;
          }
        }
        if (!joined) continue;
        zk = zq;
        const double dx = ray_x[static_cast<size_t>(uu)] * zq - pc.x();
        const double dy = ray_y[static_cast<size_t>(vv)] * zq - pc.y();
        const double dz = zq - pc.z();
        ++n;
        sx += dx;
        sy += dy;
        sz += dz;
        sxx += dx * dx;
        sxy += dx * dy;
        sxz += dx * dz;
        syy += dy * dy;
        syz += dy * dz;
        szz += dz * dz;
      }
      if (n < options.min_window_points) continue;
      const double inv = 1.0 / n;
      const double mx = sx * inv, my = sy * inv, mz = sz * inv;
      Eigen::Matrix3d cov;
      cov(0, 0) = sxx * inv - mx * mx;
      cov(1, 1) = syy * inv - my * my;
      cov(2, 2) = szz * inv - mz * mz;
      cov(0, 1) = cov(1, 0) = sxy * inv - mx * my;
      cov(0, 2) = cov(2, 0) = sxz * inv - mx * mz;
      cov(1, 2) = cov(2, 1) = syz * inv - my * mz;
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
      eig.computeDirect(cov);
      const Eigen::Vector3d lambda = eig.eigenvalues();  // ascending
      const double total = lambda.sum();
      if (!(total > 0.0) || lambda(0) > options.max_curvature * total) continue;
      Eigen::Vector3d normal = eig.eigenvectors().col(0);
      const double len = normal.norm();
      if (!(len > 0.5)) continue;
      normal /= len;
      if (normal.dot(pc) > 0.0) normal = -normal;
      out.points.push_back(pc);
      out.normals.push_back(normal);
      out.pixels.emplace_back(u, v);
    }
  }
  return out;
}

}  // namespace hs
