// Z-buffer rasteriser, shading and Kinect simulation for synthetic frames; see render.h.
// Thread-safety: pure functions; no shared state.
#include "lib/synth/render.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "lib/core/rng.h"

namespace hs {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using Eigen::Vector3f;

constexpr double kNear = 0.02;  // metres: the rasteriser's near plane

// ---------------------------------------------------------------------------------------------
// Procedural textures: value noise on a hashed integer lattice (a pure function of position and
// the material's seed, not a random stream).

inline uint32_t HashLattice(int x, int y, uint32_t seed) {
  uint32_t h = seed ^ (static_cast<uint32_t>(x) * 0x8da6b343u) ^ (static_cast<uint32_t>(y) * 0xd8163841u);
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return h;
}

// floor() without a libm call (the default x86-64 target has no SSE4.1 rounding); exact for
// |v| < 2^31.
inline int FloorInt(float v) {
  const int i = static_cast<int>(v);
  return i - (v < static_cast<float>(i));
}

inline float Lattice(int x, int y, uint32_t seed) {
  return static_cast<float>(HashLattice(x, y, seed) & 0xffffffu) * (1.0f / 16777216.0f);
}

inline float ValueNoise(float x, float y, uint32_t seed) {
  const int ix = FloorInt(x), iy = FloorInt(y);
  const float fx = static_cast<float>(ix), fy = static_cast<float>(iy);
  float tx = x - fx, ty = y - fy;
  tx = tx * tx * (3 - 2 * tx);
  ty = ty * ty * (3 - 2 * ty);
  const float a = Lattice(ix, iy, seed), b = Lattice(ix + 1, iy, seed);
  const float c = Lattice(ix, iy + 1, seed), d = Lattice(ix + 1, iy + 1, seed);
  return (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
}

inline float Frac(float v) { return v - static_cast<float>(FloorInt(v)); }

Vector3f Mix(const Vector3f& a, const Vector3f& b, float t) { return a + (b - a) * t; }

// (a, b): metric coordinates on the face, measured from one corner.
Vector3f Albedo(const SynthMaterial& m, float a, float b) {
  const float s = 1.0f / std::max(m.scale_m, 1e-4f);
  switch (m.texture) {
    case SynthTexture::kFlat:
      return m.albedo_a;
    case SynthTexture::kNoise: {
      const float n = 0.65f * ValueNoise(a * s, b * s, m.seed) +
                      0.35f * ValueNoise(a * s * 2.7f, b * s * 2.7f, m.seed + 1);
      const float t = std::clamp(0.5f + (n - 0.5f) * 2.0f * m.contrast, 0.0f, 1.0f);
      return Mix(m.albedo_a, m.albedo_b, t);
    }
    case SynthTexture::kWood: {
      const float w = b * s + 1.5f * ValueNoise(a * s * 0.15f, b * s * 0.5f, m.seed);
      const float r = std::abs(2 * Frac(w) - 1);
      return Mix(m.albedo_a, m.albedo_b, r * r * m.contrast);
    }
    case SynthTexture::kPlanks: {
      const int ir = FloorInt(b * s);
      const float tint = 0.85f + 0.3f * Lattice(ir, 7, m.seed);
      const float along = a + 1.7f * Lattice(ir, 3, m.seed);
      const float seam_b = Frac(b * s), seam_a = Frac(along / 1.2f);
      if (seam_b < 0.03f || seam_a < 0.004f) return m.albedo_b * 0.6f;
      const float w = b * s * 5.0f + 1.2f * ValueNoise(a * 2.0f, b * s * 3.0f, m.seed + ir);
      const float r = std::abs(2 * Frac(w) - 1);
      return Mix(m.albedo_a, m.albedo_b, r * r * m.contrast) * tint;
    }
    case SynthTexture::kStripesH: {
      const float t = Frac(b * s);
      if (t > 0.82f) return Mix(m.albedo_a, m.albedo_b, m.contrast);
      return m.albedo_a * (0.88f + 0.12f * t / 0.82f);
    }
    case SynthTexture::kFolds: {
      const float tri = std::abs(2 * Frac(a * s + 0.3f * ValueNoise(b, a * s * 0.3f, m.seed)) - 1);
      return m.albedo_a * (1.0f - 0.5f * m.contrast * (1.0f - tri));
    }
    case SynthTexture::kTiles: {
      const float ta = Frac(a * s), tb = Frac(b * s);
      constexpr float kGrout = 0.04f;
      if (ta < kGrout || tb < kGrout) return m.albedo_b;
      const float v = Lattice(FloorInt(a * s), FloorInt(b * s), m.seed);
      return m.albedo_a * (0.93f + 0.14f * v);
    }
  }
  return m.albedo_a;
}

// Approximately standard normal from one 64-bit draw: Irwin–Hall sum of four 16-bit uniforms,
// accurate enough for sensor noise and an order of magnitude cheaper than Box–Muller.
inline float ApproxNormal(uint64_t r) {
  const float s = static_cast<float>((r & 0xffff) + ((r >> 16) & 0xffff) + ((r >> 32) & 0xffff) +
                                     (r >> 48)) *
                  (1.0f / 65536.0f);
  return (s - 2.0f) * 1.7320508f;
}

inline float Luminance(const Vector3f& c) { return 0.2126f * c.x() + 0.7152f * c.y() + 0.0722f * c.z(); }

// ---------------------------------------------------------------------------------------------

struct PartInfo {
  Vector3d centre, half;
  double cs, sn;
  int material;
  int object;
  Vector3f n_room[6];
  Vector3f n_cam[6];
};

struct Raster {
  int w, h;
  std::vector<float> inv_z;
  std::vector<int32_t> id;  // part * 6 + face, -1 = nothing
};

struct Pt {
  double u, v, iz;
};

void FillPolygon(const Pt* pts, int n, double A, double B, double C, int32_t id, Raster& r) {
  double vmin = pts[0].v, vmax = pts[0].v, izmin = pts[0].iz, izmax = pts[0].iz;
  for (int i = 1; i < n; ++i) {
    vmin = std::min(vmin, pts[i].v);
    vmax = std::max(vmax, pts[i].v);
    izmin = std::min(izmin, pts[i].iz);
    izmax = std::max(izmax, pts[i].iz);
  }
  const int y0 = std::max(0, static_cast<int>(std::ceil(vmin)));
  const int y1 = std::min(r.h - 1, static_cast<int>(std::floor(vmax)));
  const float fmin = static_cast<float>(izmin), fmax = static_cast<float>(izmax);
  for (int y = y0; y <= y1; ++y) {
    double xl = std::numeric_limits<double>::infinity(), xr = -xl;
    for (int i = 0; i < n; ++i) {
      const Pt& p = pts[i];
      const Pt& q = pts[(i + 1) % n];
      if ((p.v <= y && q.v >= y) || (q.v <= y && p.v >= y)) {
        if (p.v == q.v) {
          xl = std::min(xl, std::min(p.u, q.u));
          xr = std::max(xr, std::max(p.u, q.u));
        } else {
          const double x = p.u + (y - p.v) * (q.u - p.u) / (q.v - p.v);
          xl = std::min(xl, x);
          xr = std::max(xr, x);
        }
      }
    }
    if (!(xl <= xr)) continue;
    const int x0 = std::max(0, static_cast<int>(std::ceil(xl)));
    const int x1 = std::min(r.w - 1, static_cast<int>(std::floor(xr)));
    if (x0 > x1) continue;
    float* zrow = r.inv_z.data() + static_cast<size_t>(y) * r.w;
    int32_t* irow = r.id.data() + static_cast<size_t>(y) * r.w;
    const double base = B * y + C;
    for (int x = x0; x <= x1; ++x) {
      // Clamped to the face's own depth range: near edge-on faces the plane equation is
      // ill-conditioned and must not produce depths the face does not have.
      const float iz = std::clamp(static_cast<float>(A * x + base), fmin, fmax);
      if (iz > zrow[x]) {
        zrow[x] = iz;
        irow[x] = id;
      }
    }
  }
}

void RasterizeParts(const SynthScene& scene, const std::vector<PartInfo>& parts, Raster& r) {
  const SynthCameraPose& cam = scene.camera;
  const Matrix3d rt = cam.room_from_camera.transpose();
  const double fx = cam.fx, fy = cam.fy, cx = cam.cx, cy = cam.cy;
  const double w = r.w, h = r.h;
  // Face corner indices into the 8 corners (bit 0: x, bit 1: y, bit 2: z), counter-clockwise
  // seen from outside; order matters only for the polygon's edge list.
  static const int kFaces[6][4] = {{1, 3, 7, 5}, {0, 4, 6, 2}, {2, 6, 7, 3},
                                   {0, 1, 5, 4}, {4, 5, 7, 6}, {0, 2, 3, 1}};
  for (size_t pi = 0; pi < parts.size(); ++pi) {
    const PartInfo& p = parts[pi];
    Vector3d corners[8];
    bool all_behind = true;
    int out_l = 0, out_r = 0, out_t = 0, out_b = 0;
    for (int k = 0; k < 8; ++k) {
      const double lx = (k & 1) ? p.half.x() : -p.half.x();
      const double ly = (k & 2) ? p.half.y() : -p.half.y();
      const double lz = (k & 4) ? p.half.z() : -p.half.z();
      const Vector3d world(p.centre.x() + p.cs * lx - p.sn * ly, p.centre.y() + p.sn * lx + p.cs * ly,
                           p.centre.z() + lz);
      const Vector3d c = rt * (world - cam.position);
      corners[k] = c;
      if (c.z() > kNear) all_behind = false;
      out_l += c.x() < -c.z() * (cx + 1) / fx;
      out_r += c.x() > c.z() * (w - cx) / fx;
      out_t += c.y() < -c.z() * (cy + 1) / fy;
      out_b += c.y() > c.z() * (h - cy) / fy;
    }
    if (all_behind || out_l == 8 || out_r == 8 || out_t == 8 || out_b == 8) continue;
    for (int f = 0; f < 6; ++f) {
      const Vector3d& c0 = corners[kFaces[f][0]];
      const Vector3d n = p.n_cam[f].cast<double>();
      const double d = n.dot(c0);
      if (d > -1e-9) continue;  // facing away (or edge-on)
      // Clip the quad at the near plane.
      Vector3d in[4], out[8];
      for (int k = 0; k < 4; ++k) in[k] = corners[kFaces[f][k]];
      int m = 0;
      for (int k = 0; k < 4; ++k) {
        const Vector3d& a = in[k];
        const Vector3d& b = in[(k + 1) % 4];
        const bool ia = a.z() >= kNear, ib = b.z() >= kNear;
        if (ia) out[m++] = a;
        if (ia != ib) out[m++] = a + (b - a) * ((kNear - a.z()) / (b.z() - a.z()));
      }
      if (m < 3) continue;
      Pt pts[8];
      for (int k = 0; k < m; ++k) {
        pts[k].u = fx * out[k].x() / out[k].z() + cx;
        pts[k].v = fy * out[k].y() / out[k].z() + cy;
        pts[k].iz = 1.0 / out[k].z();
      }
      // 1/z = (n.x x^ + n.y y^ + n.z) / d with x^ = (u - cx) / fx, y^ = (v - cy) / fy.
      const double A = n.x() / (fx * d), B = n.y() / (fy * d);
      const double C = (n.z() - n.x() * cx / fx - n.y() * cy / fy) / d;
      FillPolygon(pts, m, A, B, C, static_cast<int32_t>(pi * 6 + f), r);
    }
  }
}

// Value for a hole between valid depths zl and zr at fraction t of the way.
inline float Bridge(float zl, float zr, float t) {
  return std::abs(zl - zr) <= 0.03f * std::max(zl, zr) ? zl + (zr - zl) * t : std::max(zl, zr);
}

void FillDepth(const std::vector<float>& raw, int w, int h, float fallback, std::vector<float>& out) {
  out.assign(raw.begin(), raw.end());  // holes are 0 until filled
  bool any = false;
  for (int y = 0; y < h; ++y) {
    const float* r = raw.data() + static_cast<size_t>(y) * w;
    float* o = out.data() + static_cast<size_t>(y) * w;
    int last = -1;
    for (int x = 0; x < w; ++x) {
      if (r[x] <= 0) continue;
      any = true;
      if (last >= 0 && x - last > 1)
        for (int k = last + 1; k < x; ++k)
          o[k] = Bridge(r[last], r[x], static_cast<float>(k - last) / static_cast<float>(x - last));
      last = x;
    }
  }
  // Columns: where the row pass filled too, agreeing values are averaged, else the farther wins.
  std::vector<int> last(w, -1);
  for (int y = 0; y < h; ++y) {
    const float* r = raw.data() + static_cast<size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      if (r[x] <= 0) continue;
      const int l = last[x];
      if (l >= 0 && y - l > 1) {
        const float zl = raw[static_cast<size_t>(l) * w + x], zr = r[x];
        for (int k = l + 1; k < y; ++k) {
          const float c = Bridge(zl, zr, static_cast<float>(k - l) / static_cast<float>(y - l));
          float& o = out[static_cast<size_t>(k) * w + x];
          o = o <= 0 ? c : (std::abs(o - c) <= 0.03f * std::max(o, c) ? 0.5f * (o + c) : std::max(o, c));
        }
      }
      last[x] = y;
    }
  }
  if (!any) {
    std::fill(out.begin(), out.end(), fallback);
    return;
  }
  // Holes touching the border: nearest filled value along the row, then along the column.
  std::vector<bool> row_has(h, false);
  for (int y = 0; y < h; ++y) {
    float* r = out.data() + static_cast<size_t>(y) * w;
    int first = -1;
    for (int x = 0; x < w; ++x)
      if (r[x] > 0) {
        first = x;
        break;
      }
    if (first < 0) continue;
    row_has[y] = true;
    for (int x = 0; x < first; ++x) r[x] = r[first];
    for (int x = first + 1; x < w; ++x)
      if (r[x] <= 0) r[x] = r[x - 1];
  }
  int nearest = -1;
  for (int y = 0; y < h; ++y)
    if (row_has[y]) {
      nearest = y;
      break;
    }
  for (int y = 0; y < h; ++y) {
    if (row_has[y]) {
      nearest = y;
      continue;
    }
    std::copy_n(out.data() + static_cast<size_t>(nearest) * w, w, out.data() + static_cast<size_t>(y) * w);
  }
}

// Per-thread working memory, reused across frames: allocating ~15 MB afresh for every frame
// costs more in page faults than the rendering itself. Every buffer is fully rewritten
// before it is read, so nothing leaks from one frame into the next.
struct Scratch {
  std::vector<float> inv_z;
  std::vector<int32_t> id;
  std::vector<float> radiance, albedo_lum, cos_inc;
  std::vector<uint8_t> absorbing, img, valid;
  std::vector<uint16_t> tmp;
};

}  // namespace

StatusOr<SynthImages> RenderScene(const SynthScene& scene, const holiscene::SynthConfig& config) {
  SynthImages images;
  HS_RETURN_IF_ERROR(RenderSceneInto(scene, config, &images));
  return images;
}

Status RenderSceneInto(const SynthScene& scene, const holiscene::SynthConfig& config,
                       SynthImages* images) {
  SynthImages& out = *images;
  const SynthCameraPose& cam = scene.camera;
  const int w = cam.width, h = cam.height;
  if (w <= 0 || h <= 0)
    return Status::InvalidArgument("synth render: camera has no pixels (width/height)");
  const size_t npix = static_cast<size_t>(w) * h;
  Rng rng = FrameRng(config.seed(), "synth-render", SynthFrameId(scene.frame_index));
  const Matrix3d& rot = cam.room_from_camera;
  const Matrix3d rt = rot.transpose();

  std::vector<PartInfo> parts(scene.parts.size());
  for (size_t i = 0; i < parts.size(); ++i) {
    const SynthPart& sp = scene.parts[i];
    PartInfo& p = parts[i];
    p.centre = sp.centre;
    p.half = sp.half_size;
    p.cs = std::cos(sp.yaw);
    p.sn = std::sin(sp.yaw);
    p.material = sp.material;
    p.object = sp.object;
    const Vector3d ex(p.cs, p.sn, 0), ey(-p.sn, p.cs, 0), ez(0, 0, 1);
    const Vector3d normals[6] = {ex, -ex, ey, -ey, ez, -ez};
    for (int f = 0; f < 6; ++f) {
      p.n_room[f] = normals[f].cast<float>();
      p.n_cam[f] = (rt * normals[f]).cast<float>();
    }
  }

  thread_local Scratch scratch;
  Raster r{w, h, std::move(scratch.inv_z), std::move(scratch.id)};
  r.inv_z.assign(npix, 0.0f);
  r.id.assign(npix, -1);
  RasterizeParts(scene, parts, r);
  // Hand the buffers back to the scratch on every return path.
  struct Return {
    Scratch& s;
    Raster& r;
    ~Return() {
      s.inv_z = std::move(r.inv_z);
      s.id = std::move(r.id);
    }
  } give_back{scratch, r};

  out.width = w;
  out.height = h;
  // Every pixel of these is written below; resize keeps the caller's memory when it is reused.
  out.true_depth.resize(npix);
  out.raw_depth.resize(npix);
  out.labels.resize(npix);
  out.instances.resize(npix);
  out.rgb.resize(npix * 3);
  out.object_pixels.assign(scene.objects.size(), 0);
  out.object_instance.assign(scene.objects.size(), 0);

  // --- shading and the sensor's per-pixel view of each surface ---
  const holiscene::SynthKinectConfig& kin = config.kinect();
  std::vector<float>& radiance = scratch.radiance;
  std::vector<float>& albedo_lum = scratch.albedo_lum;
  std::vector<float>& cos_inc = scratch.cos_inc;
  std::vector<uint8_t>& absorbing = scratch.absorbing;
  radiance.resize(npix * 3);
  albedo_lum.resize(npix);
  cos_inc.resize(npix);
  absorbing.resize(npix);
  const float ambient = scene.ambient;
  const uint32_t blob_seed = static_cast<uint32_t>(rng.NextU64());
  // Per pixel everything is linear in the camera ray (x^, y^, 1) times z, so the per-part
  // forms below turn texture coordinates and room positions into a few float FMAs.
  struct PartForms {
    Vector3f g[3];  // camera-frame gradient of the part's local x, y, z along the ray, per z
    float off[3];   // local coordinate (from the part's corner) of the camera centre
  };
  std::vector<PartForms> forms(parts.size());
  for (size_t k = 0; k < parts.size(); ++k) {
    const PartInfo& p = parts[k];
    const Vector3d axes[3] = {{p.cs, p.sn, 0}, {-p.sn, p.cs, 0}, {0, 0, 1}};
    for (int a = 0; a < 3; ++a) {
      forms[k].g[a] = (rt * axes[a]).cast<float>();
      forms[k].off[a] = static_cast<float>(axes[a].dot(cam.position - p.centre) + p.half[a]);
    }
  }
  struct LightF {
    Vector3f rel;  // light position relative to the camera centre
    float intensity;
    Vector3f colour;
  };
  std::vector<LightF> lights;
  for (const SynthLight& l : scene.lights)
    lights.push_back({(l.position - cam.position).cast<float>(), l.intensity, l.colour});
  const Vector3f col0 = rot.col(0).cast<float>(), col1 = rot.col(1).cast<float>(),
                 col2 = rot.col(2).cast<float>();
  std::vector<float> xhat(w);
  for (int x = 0; x < w; ++x) xhat[x] = static_cast<float>((x - cam.cx) / cam.fx);
  for (int y = 0; y < h; ++y) {
    const float yh = static_cast<float>((y - cam.cy) / cam.fy);
    const Vector3f base = col2 + yh * col1;
    for (int x = 0; x < w; ++x) {
      const size_t i = static_cast<size_t>(y) * w + x;
      const int32_t id = r.id[i];
      if (id < 0)
        return Status::Internal("synth render: pixel (" + std::to_string(x) + ", " + std::to_string(y) +
                                ") of frame " + std::to_string(scene.frame_index) + " sees nothing");
      const int part = id / 6, f = id % 6;
      const PartInfo& p = parts[part];
      const PartForms& pf = forms[part];
      const float z = 1.0f / r.inv_z[i];
      out.true_depth[i] = z;
      const Vector3f ray(xhat[x], yh, 1.0f);
      const int ia = f < 2 ? 1 : 0, ib = f < 4 ? 2 : 1;
      const float a = pf.off[ia] + z * pf.g[ia].dot(ray);
      const float b = pf.off[ib] + z * pf.g[ib].dot(ray);
      const SynthMaterial& m = scene.materials[p.material];
      const Vector3f alb = Albedo(m, a, b);
      const Vector3f& n = p.n_room[f];
      const Vector3f rel = z * (base + xhat[x] * col0);  // surface point relative to the camera
      Vector3f light = Vector3f::Constant(ambient);
      for (const LightF& l : lights) {
        const Vector3f to = l.rel - rel;
        const float dist2 = to.squaredNorm();
        const float nd = n.dot(to);
        if (nd <= 0) continue;
        const float c = nd / std::sqrt(dist2);
        light += l.colour * std::min(4.0f, l.intensity * c * 4.0f / (dist2 + 0.25f));
      }
      const Vector3f rad = alb.cwiseProduct(light) + m.emission;
      radiance[3 * i] = rad.x();
      radiance[3 * i + 1] = rad.y();
      radiance[3 * i + 2] = rad.z();
      albedo_lum[i] = Luminance(alb);
      cos_inc[i] = std::abs(p.n_cam[f].dot(ray)) / ray.norm();
      absorbing[i] = m.ir_absorbing ? 1 : 0;
      ++out.object_pixels[p.object];
    }
  }

  // --- labels and instances: numbered per label in object order among visible objects ---
  {
    std::vector<int> next(SynthLabelNames().size() + 1, 0);
    std::vector<uint16_t> obj_label(scene.objects.size(), 0);
    for (size_t o = 0; o < scene.objects.size(); ++o) {
      const int label = scene.objects[o].label;
      if (label <= 0 || out.object_pixels[o] == 0) continue;
      if (next[label] >= 255) continue;  // uint8 instances: the 256th and later stay unlabeled
      out.object_instance[o] = ++next[label];
      obj_label[o] = static_cast<uint16_t>(label);
    }
    for (size_t i = 0; i < npix; ++i) {
      const int obj = parts[r.id[i] / 6].object;
      out.labels[i] = obj_label[obj];
      out.instances[i] = static_cast<uint8_t>(out.object_instance[obj]);
    }
  }

  // --- RGB: auto exposure, white balance, vignetting, gamma, blur, noise ---
  {
    double sum = 0;
    size_t cnt = 0;
    for (size_t i = 0; i < npix; i += 7, ++cnt)
      sum += 0.2126 * radiance[3 * i] + 0.7152 * radiance[3 * i + 1] + 0.0722 * radiance[3 * i + 2];
    const double mean = std::max(1e-6, sum / std::max<size_t>(cnt, 1));
    const double key = rng.Uniform(0.14, 0.26);
    float gain[3];
    for (int c = 0; c < 3; ++c) gain[c] = static_cast<float>(key / mean * (1.0 + 0.04 * rng.Normal()));
    gain[2] *= static_cast<float>(rng.Uniform(0.85, 1.0));  // indoor light runs warm
    constexpr int kLut = 4096;
    static const std::vector<uint8_t> lut = [] {
      std::vector<uint8_t> t(kLut);
      for (int k = 0; k < kLut; ++k)
        t[k] = static_cast<uint8_t>(std::lround(255.0 * std::pow(k / (kLut - 1.0), 1.0 / 2.2)));
      return t;
    }();
    std::vector<uint8_t>& img = scratch.img;
    img.resize(npix * 3);
    const float vig = static_cast<float>(rng.Uniform(0.1, 0.35));
    for (int y = 0; y < h; ++y) {
      const float dy = (y - 0.5f * h) / h;
      for (int x = 0; x < w; ++x) {
        const float dx = (x - 0.5f * w) / w;
        const float v = 1.0f - vig * (dx * dx + dy * dy) * 2.0f;
        const size_t i = static_cast<size_t>(y) * w + x;
        for (int c = 0; c < 3; ++c) {
          const float lin = std::clamp(radiance[3 * i + c] * gain[c] * v, 0.0f, 1.0f);
          img[3 * i + c] = lut[static_cast<int>(lin * (kLut - 1) + 0.5f)];
        }
      }
    }
    // 3x3 binomial blur (separable), borders clamped.
    std::vector<uint16_t>& tmp = scratch.tmp;
    tmp.resize(npix * 3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const int xl = std::max(0, x - 1), xr = std::min(w - 1, x + 1);
        for (int c = 0; c < 3; ++c) {
          const size_t row = static_cast<size_t>(y) * w;
          tmp[3 * (row + x) + c] = static_cast<uint16_t>(img[3 * (row + xl) + c] + 2 * img[3 * (row + x) + c] +
                                                         img[3 * (row + xr) + c]);
        }
      }
    // Sensor noise: per channel the sum of two 10-bit uniforms (triangular, scaled to the
    // configured standard deviation), one 64-bit draw a pixel.
    const float sigma = static_cast<float>(config.rgb_noise_sigma()) * 2.4494897f / 1024.0f;
    for (int y = 0; y < h; ++y) {
      const int yu = std::max(0, y - 1), yd = std::min(h - 1, y + 1);
      const uint16_t* ru = tmp.data() + 3 * static_cast<size_t>(yu) * w;
      const uint16_t* rc = tmp.data() + 3 * static_cast<size_t>(y) * w;
      const uint16_t* rd = tmp.data() + 3 * static_cast<size_t>(yd) * w;
      uint8_t* o = out.rgb.data() + 3 * static_cast<size_t>(y) * w;
      for (int k = 0; k < 3 * w; k += 3) {
        uint64_t bits = rng.NextU64();
        for (int c = 0; c < 3; ++c) {
          const int tri = static_cast<int>(bits & 1023) + static_cast<int>((bits >> 10) & 1023) - 1023;
          bits >>= 20;
          const float v = (ru[k + c] + 2 * rc[k + c] + rd[k + c]) * (1.0f / 16.0f) + sigma * tri;
          o[k + c] = static_cast<uint8_t>(std::clamp(v + 0.5f, 0.0f, 255.0f));
        }
      }
    }
  }

  // --- raw depth ---
  {
    const double fb = kin.focal_px() * kin.baseline_m();  // native 640-wide sensor units
    const double step = kin.disparity_step_px(), sigma_d = kin.disparity_noise_px();
    const float jump = static_cast<float>(kin.edge_jump_fraction());
    const float zmin = static_cast<float>(kin.min_range_m()), zmax = static_cast<float>(kin.max_range_m());
    const float graze = static_cast<float>(kin.grazing_cos_min());
    const float dark = static_cast<float>(kin.dark_albedo_max());
    const float dark_fraction = static_cast<float>(kin.dark_missing_fraction());
    // 16-bit draws, four pixels to a 64-bit number: the probability's resolution is 2^-16.
    const uint32_t drop_below = static_cast<uint32_t>(std::lround(kin.edge_missing_prob() * 65536.0));
    const float inv_blob = static_cast<float>(640.0 / (8.0 * w));
    std::vector<uint8_t>& valid = scratch.valid;
    valid.resize(npix);
    const std::vector<float>& z = out.true_depth;
    uint64_t bits = 0;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const size_t i = static_cast<size_t>(y) * w + x;
        const float zi = z[i];
        bool ok = zi >= zmin && zi <= zmax && !absorbing[i] && cos_inc[i] >= graze;
        if (ok && albedo_lum[i] < dark) {
          if (ValueNoise(x * inv_blob, y * inv_blob, blob_seed) < dark_fraction) ok = false;
        }
        // Discontinuity: a 4-neighbour nearer or farther by more than `jump` of this depth.
        const float lim = jump * zi;
        bool edge = false;
        if (x > 0) edge |= std::abs(z[i - 1] - zi) > lim;
        if (x + 1 < w) edge |= std::abs(z[i + 1] - zi) > lim;
        if (y > 0) edge |= std::abs(z[i - w] - zi) > lim;
        if (y + 1 < h) edge |= std::abs(z[i + w] - zi) > lim;
        // Drawn for every pixel so the stream does not depend on which pixels are edges.
        if ((i & 3) == 0) bits = rng.NextU64();
        const bool drop = static_cast<uint32_t>((bits >> (16 * (i & 3))) & 0xffff) < drop_below;
        if (edge && drop) ok = false;
        valid[i] = ok;
      }
    }
    if (kin.projector_shadows()) {
      // Projector at +baseline along the camera's x: a pixel is lit only if no pixel to its right
      // maps to a projector column at or left of its own (u - disparity).
      const double fb_img = cam.fx * kin.baseline_m();
      for (int y = 0; y < h; ++y) {
        double min_up = std::numeric_limits<double>::infinity();
        for (int x = w - 1; x >= 0; --x) {
          const size_t i = static_cast<size_t>(y) * w + x;
          const double up = x - fb_img / z[i];
          if (up > min_up + 0.5) valid[i] = 0;
          min_up = std::min(min_up, up);
        }
      }
    }
    for (size_t i = 0; i < npix; ++i) {
      const double noise = sigma_d * ApproxNormal(rng.NextU64());
      out.raw_depth[i] = 0.0f;
      if (!valid[i]) continue;
      double d = fb / z[i] + noise;
      if (step > 0) d = static_cast<double>(static_cast<int64_t>(d / step + 0.5)) * step;  // d > 0
      if (d <= 0) continue;
      out.raw_depth[i] = static_cast<float>(fb / d);
    }
  }
  FillDepth(out.raw_depth, w, h, static_cast<float>(kin.max_range_m()), out.depth);

  // --- accelerometer ---
  {
    Vector3d up = rt * Vector3d(0, 0, 1);
    const Vector3d helper = std::abs(up.x()) < 0.9 ? Vector3d(1, 0, 0) : Vector3d(0, 1, 0);
    const Vector3d e1 = up.cross(helper).normalized(), e2 = up.cross(e1);
    const double s = config.accel_noise_deg() * std::numbers::pi / 180.0;
    up = (up + s * rng.Normal() * e1 + s * rng.Normal() * e2).normalized();
    out.accel = {static_cast<float>(up.x()), static_cast<float>(up.y()), static_cast<float>(up.z()),
                 static_cast<float>(std::asin(std::clamp(up.z(), -1.0, 1.0)) * 180.0 / std::numbers::pi)};
  }
  return Status::OK();
}

}  // namespace hs
