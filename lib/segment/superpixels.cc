// SLIC RGB-D superpixels and graph-contraction helpers. See superpixels.h.
// Thread-safety: reentrant; all scratch is local to the call.
#include "lib/segment/superpixels.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <queue>
#include <string>
#include <utility>

#include <opencv2/imgproc.hpp>

namespace hs {

namespace {

std::string Num(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  return buffer;
}

Status CheckImage(const cv::Mat& image, int type, const char* type_name, const cv::Size& size,
                  const char* field) {
  if (image.type() != type) {
    return Status::InvalidArgument(std::string(field) + ": must be " + type_name);
  }
  if (image.size() != size) {
    return Status::InvalidArgument(std::string(field) + ": size " + std::to_string(image.cols) +
                                   "x" + std::to_string(image.rows) + " differs from " +
                                   std::to_string(size.width) + "x" +
                                   std::to_string(size.height));
  }
  return Status::OK();
}

Status CheckLabels(const cv::Mat& labels, int count) {
  if (count < 1) return Status::InvalidArgument("count: " + std::to_string(count) + " is < 1");
  if (labels.empty()) return Status::InvalidArgument("labels: empty");
  if (labels.type() != CV_32SC1) return Status::InvalidArgument("labels: must be CV_32SC1");
  for (int y = 0; y < labels.rows; ++y) {
    const int32_t* row = labels.ptr<int32_t>(y);
    for (int x = 0; x < labels.cols; ++x) {
      if (static_cast<uint32_t>(row[x]) >= static_cast<uint32_t>(count)) {
        return Status::InvalidArgument("labels: value " + std::to_string(row[x]) + " at (" +
                                       std::to_string(x) + ", " + std::to_string(y) +
                                       ") is not in [0, " + std::to_string(count) + ")");
      }
    }
  }
  return Status::OK();
}

// Every per-pixel buffer of one call, carved from one allocation. glibc's malloc keeps a freed
// block for the next call when it is the largest it has seen (it raises its mmap and trim
// thresholds to it), whereas a dozen separate 300 KB buffers go back to the kernel and are
// page-faulted in again on every call: ~730 faults per 320x240 frame, a quarter of the time.
struct Scratch {
  explicit Scratch(size_t n) {
    const size_t plane = (n * 4 + 63) / 64 * 64;  // bytes, a multiple of the cache line
    const size_t lab_bytes = (n * 3 + 63) / 64 * 64;
    storage.reset(new std::byte[8 * plane + lab_bytes + 64]);
    std::byte* p = storage.get();
    p += (64 - reinterpret_cast<uintptr_t>(p) % 64) % 64;
    float* floats[6];
    for (float*& plane_ptr : floats) {
      plane_ptr = reinterpret_cast<float*>(p);
      p += plane;
    }
    l = floats[0];
    a = floats[1];
    b = floats[2];
    z = floats[3];
    valid = floats[4];
    distance = floats[5];
    labels = reinterpret_cast<int32_t*>(p);
    p += plane;
    components = reinterpret_cast<int32_t*>(p);
    p += plane;
    lab = reinterpret_cast<uint8_t*>(p);
  }

  std::unique_ptr<std::byte[]> storage;
  float* l;             // CIELab L in [0, 100]
  float* a;             // CIELab a
  float* b;             // CIELab b
  float* z;             // ln(depth), 0 where missing
  float* valid;         // 1 where depth is valid, else 0
  float* distance;      // the seed cost, then D^2 to the assigned centre
  int32_t* labels;      // SLIC labels
  int32_t* components;  // connected components of the SLIC labels
  uint8_t* lab;         // 8-bit Lab, 3 bytes per pixel
};

// The per-pixel feature, as planes of w * h floats in raster order (views into a Scratch).
struct Features {
  int width = 0;
  int height = 0;
  const float* l;
  const float* a;
  const float* b;
  const float* z;
  const float* valid;
};

Features ComputeFeatures(const cv::Mat& rgb, const cv::Mat& depth, Scratch* scratch) {
  Features f;
  f.width = rgb.cols;
  f.height = rgb.rows;
  // OpenCV's 8-bit RGB -> Lab is integer arithmetic (bit-exact on every platform); it stores
  // L * 255 / 100, a + 128, b + 128. cvtColor writes into the given buffer (same size, type).
  cv::Mat lab(f.height, f.width, CV_8UC3, scratch->lab);
  cv::cvtColor(rgb, lab, cv::COLOR_RGB2Lab);
  constexpr float kLScale = 100.0f / 255.0f;
  const size_t n = static_cast<size_t>(f.width) * f.height;
  for (size_t i = 0; i < n; ++i) {
    scratch->l[i] = static_cast<float>(scratch->lab[3 * i]) * kLScale;
    scratch->a[i] = static_cast<float>(scratch->lab[3 * i + 1]) - 128.0f;
    scratch->b[i] = static_cast<float>(scratch->lab[3 * i + 2]) - 128.0f;
  }
  std::fill(scratch->z, scratch->z + n, 0.0f);
  std::fill(scratch->valid, scratch->valid + n, 0.0f);
  if (!depth.empty()) {
    size_t i = 0;
    for (int y = 0; y < f.height; ++y) {
      const float* row = depth.ptr<float>(y);
      for (int x = 0; x < f.width; ++x, ++i) {
        const float d = row[x];
        if (std::isfinite(d) && d > 0.0f) {
          scratch->z[i] = std::log(d);
          scratch->valid[i] = 1.0f;
        }
      }
    }
  }
  f.l = scratch->l;
  f.a = scratch->a;
  f.b = scratch->b;
  f.z = scratch->z;
  f.valid = scratch->valid;
  return f;
}

struct Centre {
  float l = 0, a = 0, b = 0, z = 0, x = 0, y = 0;
  float valid = 0;  // 1 when the centre has a depth
};

// The cost minimised by seed perturbation at every pixel: the boundary map, or the squared
// central-difference gradient of the feature weighted as in D^2 (neighbours clamped at the
// border; the depth part only where both neighbours have depth).
void SeedCost(const Features& f, const cv::Mat& boundary, float inv_m2, float inv_z2,
              float* cost) {
  const int w = f.width;
  const int h = f.height;
  if (!boundary.empty()) {
    size_t i = 0;
    for (int y = 0; y < h; ++y) {
      const float* row = boundary.ptr<float>(y);
      for (int x = 0; x < w; ++x, ++i) cost[i] = std::isfinite(row[x]) ? row[x] : 1.0f;
    }
    return;
  }
  auto diff2 = [&](size_t p, size_t q) {
    const float dl = f.l[p] - f.l[q];
    const float da = f.a[p] - f.a[q];
    const float db = f.b[p] - f.b[q];
    const float dz = f.z[p] - f.z[q];
    return (dl * dl + da * da + db * db) * inv_m2 + f.valid[p] * f.valid[q] * dz * dz * inv_z2;
  };
  for (int y = 0; y < h; ++y) {
    const size_t up = static_cast<size_t>(std::max(y - 1, 0)) * w;
    const size_t down = static_cast<size_t>(std::min(y + 1, h - 1)) * w;
    const size_t row = static_cast<size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      const size_t left = row + std::max(x - 1, 0);
      const size_t right = row + std::min(x + 1, w - 1);
      cost[row + x] = diff2(left, right) + diff2(up + x, down + x);
    }
  }
}

int32_t FindRoot(std::vector<int32_t>& parent, int32_t c) {
  while (parent[c] != c) {
    parent[c] = parent[parent[c]];
    c = parent[c];
  }
  return c;
}

// The 4-connected components of equal label, numbered 0..n-1 in raster order of their first
// pixel (written to `components`); returns n. Two passes with union-find over provisional ids;
// a union keeps the smaller id as the root, so every parent is <= its child and the root of a
// component is the id created at its first pixel.
int ConnectedComponents(const int32_t* labels, int w, int h, int32_t* comp) {
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<int32_t> parent;
  parent.reserve(n / 16 + 16);
  for (int y = 0; y < h; ++y) {
    const size_t row = static_cast<size_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      const size_t i = row + x;
      const int32_t label = labels[i];
      const bool same_left = x > 0 && labels[i - 1] == label;
      const bool same_up = y > 0 && labels[i - w] == label;
      int32_t c;
      if (same_left) {
        c = comp[i - 1];
        if (same_up && comp[i - w] != c) {
          const int32_t ru = FindRoot(parent, comp[i - w]);
          const int32_t rc = FindRoot(parent, c);
          if (ru < rc) parent[rc] = ru;
          if (rc < ru) parent[ru] = rc;
        }
      } else if (same_up) {
        c = comp[i - w];
      } else {
        c = static_cast<int32_t>(parent.size());
        parent.push_back(c);
      }
      comp[i] = c;
    }
  }
  // parent[p] <= p, so the number of parent[p] is final when p is reached.
  std::vector<int32_t> number(parent.size());
  int count = 0;
  for (size_t p = 0; p < parent.size(); ++p) {
    number[p] = parent[p] == static_cast<int32_t>(p) ? count++ : number[parent[p]];
  }
  for (size_t i = 0; i < n; ++i) comp[i] = number[comp[i]];
  return count;
}

// Step (4) of the file comment: writes the final labels, numbered in raster order of their
// first pixel, and returns their count.
// `comp` is scratch for the components.
int EnforceConnectivity(const Features& f, const int32_t* slic_labels, double min_size,
                        float inv_m2, float inv_z2, int32_t* comp, int32_t* out_labels,
                        size_t out_stride) {
  const int w = f.width;
  const int h = f.height;
  const size_t n = static_cast<size_t>(w) * h;
  const int num_comps = ConnectedComponents(slic_labels, w, h, comp);

  // Union-find over the components; the feature sums of a set are held at its root.
  std::vector<int32_t> parent(num_comps);
  for (int c = 0; c < num_comps; ++c) parent[c] = c;
  std::vector<int> size(num_comps, 0);
  std::vector<int> count_z(num_comps, 0);
  std::vector<double> sum_l(num_comps, 0.0), sum_a(num_comps, 0.0), sum_b(num_comps, 0.0);
  std::vector<double> sum_z(num_comps, 0.0);
  for (size_t i = 0; i < n; ++i) {
    const int c = comp[i];
    ++size[c];
    sum_l[c] += f.l[i];
    sum_a[c] += f.a[i];
    sum_b[c] += f.b[i];
    if (f.valid[i] != 0.0f) {
      sum_z[c] += f.z[i];
      ++count_z[c];
    }
  }

  std::vector<uint8_t> small(num_comps);
  bool any_small = false;
  for (int c = 0; c < num_comps; ++c) {
    small[c] = size[c] < min_size;
    any_small = any_small || small[c];
  }
  if (any_small && num_comps > 1) {
    // Neighbours of the small components only: a set that reaches min_size is never merged
    // again, and the list of a merged set is the concatenation of its members' lists.
    // Lists may hold repeats; they are skipped when consecutive.
    std::vector<std::vector<int32_t>> adjacent(num_comps);
    auto link = [&](int32_t p, int32_t q) {
      if (small[p] && (adjacent[p].empty() || adjacent[p].back() != q)) adjacent[p].push_back(q);
      if (small[q] && (adjacent[q].empty() || adjacent[q].back() != p)) adjacent[q].push_back(p);
    };
    for (int y = 0; y < h; ++y) {
      const int32_t* row = comp + static_cast<size_t>(y) * w;
      const int32_t* next = y + 1 < h ? row + w : nullptr;
      for (int x = 0; x < w; ++x) {
        if (x + 1 < w && row[x + 1] != row[x]) link(row[x], row[x + 1]);
        if (next && next[x] != row[x]) link(row[x], next[x]);
      }
    }

    // Smallest first (ties to the lower id); stale entries are skipped.
    using Entry = std::pair<int, int32_t>;  // (size, root)
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue;
    for (int c = 0; c < num_comps; ++c) {
      if (small[c]) queue.push({size[c], c});
    }
    while (!queue.empty()) {
      const auto [set_size, c] = queue.top();
      queue.pop();
      if (parent[c] != c || size[c] != set_size) continue;
      const double l_c = sum_l[c] / size[c];
      const double a_c = sum_a[c] / size[c];
      const double b_c = sum_b[c] / size[c];
      const double z_c = count_z[c] > 0 ? sum_z[c] / count_z[c] : 0.0;
      int32_t best = -1;
      double best_distance = std::numeric_limits<double>::infinity();
      for (const int32_t neighbour : adjacent[c]) {
        const int32_t t = FindRoot(parent, neighbour);
        if (t == c) continue;
        const double dl = sum_l[t] / size[t] - l_c;
        const double da = sum_a[t] / size[t] - a_c;
        const double db = sum_b[t] / size[t] - b_c;
        double distance = (dl * dl + da * da + db * db) * inv_m2;
        if (count_z[c] > 0 && count_z[t] > 0) {
          const double dz = sum_z[t] / count_z[t] - z_c;
          distance += dz * dz * inv_z2;
        }
        if (distance < best_distance || (distance == best_distance && t < best)) {
          best_distance = distance;
          best = t;
        }
      }
      if (best < 0) continue;  // the whole image is this one set
      parent[c] = best;
      size[best] += size[c];
      sum_l[best] += sum_l[c];
      sum_a[best] += sum_a[c];
      sum_b[best] += sum_b[c];
      sum_z[best] += sum_z[c];
      count_z[best] += count_z[c];
      if (size[best] < min_size) {
        std::vector<int32_t>& into = adjacent[best];
        into.insert(into.end(), adjacent[c].begin(), adjacent[c].end());
        queue.push({size[best], best});
      }
      std::vector<int32_t>().swap(adjacent[c]);
    }
  }

  // A set's first pixel is that of its lowest component, so numbering the sets in order of
  // their lowest component numbers them in raster order of their first pixel.
  std::vector<int32_t> final_label(num_comps, -1);
  std::vector<int32_t> root_number(num_comps, -1);
  int count = 0;
  for (int c = 0; c < num_comps; ++c) {
    const int32_t root = FindRoot(parent, c);
    if (root_number[root] < 0) root_number[root] = count++;
    final_label[c] = root_number[root];
  }
  for (int y = 0; y < h; ++y) {
    const int32_t* in = comp + static_cast<size_t>(y) * w;
    int32_t* out = out_labels + static_cast<size_t>(y) * out_stride;
    for (int x = 0; x < w; ++x) out[x] = final_label[in[x]];
  }
  return count;
}

// Open-addressing hash table from a label pair to its accumulated weight.
class PairTable {
 public:
  explicit PairTable(size_t expected) {
    size_t capacity = 64;
    while (capacity < 2 * expected) capacity *= 2;
    Resize(capacity);
  }

  void Add(uint32_t u, uint32_t v, double weight) {
    const uint64_t key = u < v ? (static_cast<uint64_t>(u) << 32 | v)
                               : (static_cast<uint64_t>(v) << 32 | u);
    size_t slot = Slot(key);
    while (true) {
      Cell& cell = cells_[slot];
      if (cell.key == key) {
        cell.weight += weight;
        ++cell.pairs;
        return;
      }
      if (cell.key == kEmpty) {
        cell = {key, weight, 1};
        if (++size_ * 2 > cells_.size()) Resize(cells_.size() * 2);
        return;
      }
      slot = (slot + 1) & mask_;
    }
  }

  std::vector<SuperpixelEdge> SortedEdges() const {
    std::vector<const Cell*> used;
    used.reserve(size_);
    for (const Cell& cell : cells_) {
      if (cell.key != kEmpty) used.push_back(&cell);
    }
    std::sort(used.begin(), used.end(),
              [](const Cell* p, const Cell* q) { return p->key < q->key; });
    std::vector<SuperpixelEdge> edges;
    edges.reserve(used.size());
    for (const Cell* cell : used) {
      edges.push_back({static_cast<int>(cell->key >> 32),
                       static_cast<int>(cell->key & 0xffffffffu), cell->weight, cell->pairs});
    }
    return edges;
  }

 private:
  // Never a valid key: labels are < 2^31, so a == b == 0xffffffff cannot occur.
  static constexpr uint64_t kEmpty = ~uint64_t{0};
  struct Cell {
    uint64_t key = kEmpty;
    double weight = 0;
    int pairs = 0;
  };

  size_t Slot(uint64_t key) const {
    return static_cast<size_t>((key * 0x9E3779B97F4A7C15ull) >> shift_) & mask_;
  }

  void Resize(size_t capacity) {
    std::vector<Cell> old = std::move(cells_);
    cells_.assign(capacity, Cell{});
    mask_ = capacity - 1;
    shift_ = 64;
    for (size_t c = capacity; c > 1; c >>= 1) --shift_;
    for (const Cell& cell : old) {
      if (cell.key == kEmpty) continue;
      size_t slot = Slot(cell.key);
      while (cells_[slot].key != kEmpty) slot = (slot + 1) & mask_;
      cells_[slot] = cell;
    }
  }

  std::vector<Cell> cells_;
  size_t mask_ = 0;
  int shift_ = 0;
  size_t size_ = 0;
};

}  // namespace

Status SuperpixelOptions::Check() const {
  if (region_size < 1 || region_size > 10000) {
    return Status::InvalidArgument("region_size: " + std::to_string(region_size) +
                                   " is not in [1, 10000]");
  }
  if (!(std::isfinite(compactness) && compactness > 0.0 && compactness <= 1000.0)) {
    return Status::InvalidArgument("compactness: " + Num(compactness) + " is not in (0, 1000]");
  }
  if (!(std::isfinite(depth_scale) && depth_scale > 0.0 && depth_scale <= 100.0)) {
    return Status::InvalidArgument("depth_scale: " + Num(depth_scale) + " is not in (0, 100]");
  }
  if (iterations < 1 || iterations > 100) {
    return Status::InvalidArgument("iterations: " + std::to_string(iterations) +
                                   " is not in [1, 100]");
  }
  if (!(std::isfinite(min_size_fraction) && min_size_fraction >= 0.0 &&
        min_size_fraction <= 4.0)) {
    return Status::InvalidArgument("min_size_fraction: " + Num(min_size_fraction) +
                                   " is not in [0, 4]");
  }
  return Status::OK();
}

StatusOr<Superpixels> ComputeSuperpixels(const cv::Mat& rgb, const cv::Mat& depth,
                                         const cv::Mat& boundary,
                                         const SuperpixelOptions& options) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  if (rgb.empty()) return Status::InvalidArgument("rgb: empty");
  if (rgb.type() != CV_8UC3) return Status::InvalidArgument("rgb: must be CV_8UC3 (R, G, B)");
  if (!depth.empty()) {
    HS_RETURN_IF_ERROR(CheckImage(depth, CV_32FC1, "CV_32FC1 (metres)", rgb.size(), "depth"));
    for (int y = 0; y < depth.rows; ++y) {
      const float* row = depth.ptr<float>(y);
      for (int x = 0; x < depth.cols; ++x) {
        if (row[x] < 0.0f) {
          return Status::InvalidArgument("depth: negative value " + Num(row[x]) + " at (" +
                                         std::to_string(x) + ", " + std::to_string(y) + ")");
        }
      }
    }
  }
  if (!boundary.empty()) {
    HS_RETURN_IF_ERROR(
        CheckImage(boundary, CV_32FC1, "CV_32FC1 (probability)", rgb.size(), "boundary"));
  }

  const int w = rgb.cols;
  const int h = rgb.rows;
  const size_t n = static_cast<size_t>(w) * h;
  Scratch scratch(n);
  const Features f = ComputeFeatures(rgb, depth, &scratch);

  // Seed grid.
  const int s = options.region_size;
  const int nx = std::max(1, static_cast<int>(std::lround(static_cast<double>(w) / s)));
  const int ny = std::max(1, static_cast<int>(std::lround(static_cast<double>(h) / s)));
  const double step_x = static_cast<double>(w) / nx;
  const double step_y = static_cast<double>(h) / ny;
  const int half_x = static_cast<int>(std::ceil(step_x));
  const int half_y = static_cast<int>(std::ceil(step_y));
  const float inv_s2 = static_cast<float>(1.0 / (step_x * step_y));
  const float inv_m2 = static_cast<float>(1.0 / (options.compactness * options.compactness));
  const float inv_z2 = static_cast<float>(1.0 / (options.depth_scale * options.depth_scale));

  const float* seed_cost = scratch.distance;
  if (options.perturb_seeds) SeedCost(f, boundary, inv_m2, inv_z2, scratch.distance);
  std::vector<Centre> centres;
  centres.reserve(static_cast<size_t>(nx) * ny);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      int sx = std::min(w - 1, static_cast<int>((i + 0.5) * step_x));
      int sy = std::min(h - 1, static_cast<int>((j + 0.5) * step_y));
      if (options.perturb_seeds) {
        const int cx = sx;
        const int cy = sy;
        float best = seed_cost[static_cast<size_t>(cy) * w + cx];
        for (int y = std::max(0, cy - 1); y <= std::min(h - 1, cy + 1); ++y) {
          for (int x = std::max(0, cx - 1); x <= std::min(w - 1, cx + 1); ++x) {
            const float c = seed_cost[static_cast<size_t>(y) * w + x];
            if (c < best) {
              best = c;
              sx = x;
              sy = y;
            }
          }
        }
      }
      const size_t p = static_cast<size_t>(sy) * w + sx;
      centres.push_back({f.l[p], f.a[p], f.b[p], f.z[p], static_cast<float>(sx),
                         static_cast<float>(sy), f.valid[p]});
    }
  }
  const int k_count = static_cast<int>(centres.size());

  // Initial labels: the grid cell, so that a pixel no window reaches still has one.
  int32_t* labels = scratch.labels;
  for (int y = 0; y < h; ++y) {
    const int j = std::min(ny - 1, static_cast<int>(y / step_y));
    for (int x = 0; x < w; ++x) {
      const int i = std::min(nx - 1, static_cast<int>(x / step_x));
      labels[static_cast<size_t>(y) * w + x] = j * nx + i;
    }
  }

  std::vector<float> xs(w);
  for (int x = 0; x < w; ++x) xs[x] = static_cast<float>(x);
  struct Sums {
    double l, a, b, z, x, y;
    int n, n_z;
  };
  std::vector<Sums> sums(k_count);
  for (int iteration = 0; iteration < options.iterations; ++iteration) {
    std::fill(scratch.distance, scratch.distance + n, std::numeric_limits<float>::infinity());
    for (int k = 0; k < k_count; ++k) {
      const Centre& c = centres[k];
      const int x0 = std::max(0, static_cast<int>(c.x) - half_x);
      const int x1 = std::min(w - 1, static_cast<int>(c.x) + half_x);
      const int y0 = std::max(0, static_cast<int>(c.y) - half_y);
      const int y1 = std::min(h - 1, static_cast<int>(c.y) + half_y);
      const float depth_weight = c.valid * inv_z2;
      for (int y = y0; y <= y1; ++y) {
        const size_t row = static_cast<size_t>(y) * w;
        const float* l = f.l + row;
        const float* a = f.a + row;
        const float* b = f.b + row;
        const float* z = f.z + row;
        const float* valid = f.valid + row;
        float* dist = scratch.distance + row;
        int32_t* label = labels + row;
        const float dy = static_cast<float>(y) - c.y;
        const float dy2 = dy * dy * inv_s2;
        for (int x = x0; x <= x1; ++x) {
          const float dl = l[x] - c.l;
          const float da = a[x] - c.a;
          const float db = b[x] - c.b;
          const float dz = z[x] - c.z;
          const float dx = xs[x] - c.x;
          const float d = (dl * dl + da * da + db * db) * inv_m2 + (dx * dx * inv_s2 + dy2) +
                          valid[x] * depth_weight * (dz * dz);
          // Branch-free so that the loop vectorises: all-ones where this centre is closer.
          const int32_t closer = -static_cast<int32_t>(d < dist[x]);
          dist[x] = std::min(dist[x], d);
          label[x] = (k & closer) | (label[x] & ~closer);
        }
      }
    }

    std::fill(sums.begin(), sums.end(), Sums{0, 0, 0, 0, 0, 0, 0, 0});
    size_t i = 0;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x, ++i) {
        Sums& sk = sums[labels[i]];
        sk.l += f.l[i];
        sk.a += f.a[i];
        sk.b += f.b[i];
        sk.z += f.z[i];  // 0 where depth is missing
        sk.x += x;
        sk.y += y;
        ++sk.n;
        sk.n_z += f.valid[i] != 0.0f;
      }
    }
    for (int k = 0; k < k_count; ++k) {
      const Sums& sk = sums[k];
      if (sk.n == 0) continue;
      Centre& c = centres[k];
      c.l = static_cast<float>(sk.l / sk.n);
      c.a = static_cast<float>(sk.a / sk.n);
      c.b = static_cast<float>(sk.b / sk.n);
      c.x = static_cast<float>(sk.x / sk.n);
      c.y = static_cast<float>(sk.y / sk.n);
      c.z = sk.n_z > 0 ? static_cast<float>(sk.z / sk.n_z) : 0.0f;
      c.valid = sk.n_z > 0 ? 1.0f : 0.0f;
    }
  }

  Superpixels result;
  result.labels.create(h, w, CV_32SC1);
  const double min_size = options.min_size_fraction * step_x * step_y;
  result.count = EnforceConnectivity(f, labels, min_size, inv_m2, inv_z2, scratch.components,
                                     result.labels.ptr<int32_t>(0), result.labels.step1());
  return result;
}

StatusOr<std::vector<SuperpixelEdge>> ContractPixelEdges(const cv::Mat& labels, int count,
                                                         const PixelPairWeights& weights) {
  HS_RETURN_IF_ERROR(CheckLabels(labels, count));
  const struct {
    const cv::Mat& image;
    const char* field;
  } directions[] = {{weights.right, "weights.right"},
                    {weights.down, "weights.down"},
                    {weights.down_right, "weights.down_right"},
                    {weights.down_left, "weights.down_left"}};
  for (const auto& d : directions) {
    if (d.image.empty()) continue;
    HS_RETURN_IF_ERROR(CheckImage(d.image, CV_32FC1, "CV_32FC1", labels.size(), d.field));
  }

  const int w = labels.cols;
  const int h = labels.rows;
  // A labelling of compact regions has ~3 neighbours per label in each direction; the table
  // grows as needed, so the guess is capped by the pixel count for a sparse labelling.
  PairTable table(std::min(static_cast<size_t>(count) * 4, static_cast<size_t>(w) * h));
  for (int y = 0; y < h; ++y) {
    const int32_t* row = labels.ptr<int32_t>(y);
    const int32_t* next = y + 1 < h ? labels.ptr<int32_t>(y + 1) : nullptr;
    const float* right = weights.right.empty() ? nullptr : weights.right.ptr<float>(y);
    const float* down = weights.down.empty() || !next ? nullptr : weights.down.ptr<float>(y);
    const float* down_right =
        weights.down_right.empty() || !next ? nullptr : weights.down_right.ptr<float>(y);
    const float* down_left =
        weights.down_left.empty() || !next ? nullptr : weights.down_left.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const uint32_t u = static_cast<uint32_t>(row[x]);
      if (right && x + 1 < w && static_cast<uint32_t>(row[x + 1]) != u) {
        table.Add(u, static_cast<uint32_t>(row[x + 1]), right[x]);
      }
      if (down && static_cast<uint32_t>(next[x]) != u) {
        table.Add(u, static_cast<uint32_t>(next[x]), down[x]);
      }
      if (down_right && x + 1 < w && static_cast<uint32_t>(next[x + 1]) != u) {
        table.Add(u, static_cast<uint32_t>(next[x + 1]), down_right[x]);
      }
      if (down_left && x > 0 && static_cast<uint32_t>(next[x - 1]) != u) {
        table.Add(u, static_cast<uint32_t>(next[x - 1]), down_left[x]);
      }
    }
  }
  return table.SortedEdges();
}

StatusOr<std::vector<double>> SumPerLabel(const cv::Mat& labels, int count, const cv::Mat& image) {
  HS_RETURN_IF_ERROR(CheckLabels(labels, count));
  if (image.type() != CV_32FC1 && image.type() != CV_64FC1) {
    return Status::InvalidArgument("image: must be CV_32FC1 or CV_64FC1");
  }
  HS_RETURN_IF_ERROR(CheckImage(image, image.type(), "", labels.size(), "image"));
  std::vector<double> sums(count, 0.0);
  for (int y = 0; y < labels.rows; ++y) {
    const int32_t* row = labels.ptr<int32_t>(y);
    if (image.type() == CV_32FC1) {
      const float* values = image.ptr<float>(y);
      for (int x = 0; x < labels.cols; ++x) sums[row[x]] += values[x];
    } else {
      const double* values = image.ptr<double>(y);
      for (int x = 0; x < labels.cols; ++x) sums[row[x]] += values[x];
    }
  }
  return sums;
}

StatusOr<std::vector<int>> PixelCountPerLabel(const cv::Mat& labels, int count) {
  HS_RETURN_IF_ERROR(CheckLabels(labels, count));
  std::vector<int> counts(count, 0);
  for (int y = 0; y < labels.rows; ++y) {
    const int32_t* row = labels.ptr<int32_t>(y);
    for (int x = 0; x < labels.cols; ++x) ++counts[row[x]];
  }
  return counts;
}

StatusOr<cv::Mat> MaskFromSelection(const cv::Mat& labels, int count,
                                    std::span<const uint8_t> selected) {
  HS_RETURN_IF_ERROR(CheckLabels(labels, count));
  if (selected.size() != static_cast<size_t>(count)) {
    return Status::InvalidArgument("selected: size " + std::to_string(selected.size()) +
                                   " differs from count " + std::to_string(count));
  }
  cv::Mat mask(labels.size(), CV_8UC1);
  for (int y = 0; y < labels.rows; ++y) {
    const int32_t* row = labels.ptr<int32_t>(y);
    uint8_t* out = mask.ptr<uint8_t>(y);
    for (int x = 0; x < labels.cols; ++x) out[x] = selected[row[x]] ? 255 : 0;
  }
  return mask;
}

}  // namespace hs
