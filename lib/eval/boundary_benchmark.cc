// The BSDS boundary benchmark: thinning, maximum matching within a tolerance, PR scores. See
// boundary_benchmark.h. Thread-safety: reentrant; the thinning tables are built once, on first
// use, by a thread-safe static initialisation.
#include "lib/eval/boundary_benchmark.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

namespace hs {

namespace {

// Relative slack on the squared tolerance, so that a tolerance that is an exact integer number
// of pixels in real arithmetic stays inclusive after floating-point rounding.
constexpr double kToleranceSlack = 1e-9;
constexpr int32_t kUnreached = std::numeric_limits<int32_t>::max();

std::string PixelName(int x, int y) {
  return "(x=" + std::to_string(x) + ", y=" + std::to_string(y) + ")";
}

std::string SizeName(cv::Size size) {
  return std::to_string(size.width) + "x" + std::to_string(size.height);
}

Status CheckMask(const cv::Mat& mask, const std::string& name, cv::Size size) {
  if (mask.type() != CV_8UC1) return Status::InvalidArgument(name + ": must be CV_8UC1");
  if (mask.size() != size) {
    return Status::InvalidArgument(name + ": size " + SizeName(mask.size()) +
                                   " differs from the prediction's " + SizeName(size));
  }
  return Status::OK();
}

// ---------------------------------------------------------------------------------------------
// Thinning (Lam, Lee, Suen 1992, as bwmorph 'thin').

// Neighbourhood codes: bit i - 1 holds x_i, with x_1 = east and then counter-clockwise
// (x_3 = north = the row above, x_5 = west, x_7 = south).
struct ThinningTables {
  std::array<std::array<uint8_t, 256>, 2> deletable{};
};

ThinningTables BuildThinningTables() {
  ThinningTables tables;
  for (int code = 0; code < 256; ++code) {
    std::array<bool, 10> x{};
    for (int i = 1; i <= 8; ++i) x[i] = ((code >> (i - 1)) & 1) != 0;
    x[9] = x[1];
    int crossings = 0;  // X_H: how many 4-neighbours start a run of set neighbours
    int n1 = 0;
    int n2 = 0;
    for (int k = 1; k <= 4; ++k) {
      if (!x[2 * k - 1] && (x[2 * k] || x[2 * k + 1])) ++crossings;
      if (x[2 * k - 1] || x[2 * k]) ++n1;
      if (x[2 * k] || x[2 * k + 1]) ++n2;
    }
    const int n_min = std::min(n1, n2);
    const bool g1 = crossings == 1;
    const bool g2 = n_min >= 2 && n_min <= 3;
    // G3: (x2 | x3 | !x8) & x1 == 0, G3': (x6 | x7 | !x4) & x5 == 0.
    const bool g3 = !((x[2] || x[3] || !x[8]) && x[1]);
    const bool g3_prime = !((x[6] || x[7] || !x[4]) && x[5]);
    tables.deletable[0][code] = (g1 && g2 && g3) ? 1 : 0;
    tables.deletable[1][code] = (g1 && g2 && g3_prime) ? 1 : 0;
  }
  return tables;
}

const ThinningTables& Tables() {
  static const ThinningTables tables = BuildThinningTables();
  return tables;
}

// Thins sets of pixels on a zero-padded (height + 2) x (width + 2) grid. Each subiteration
// only re-tests pixels whose neighbourhood changed since they were last tested by that
// subiteration (or never tested): an untouched pixel that was not deletable still is not, so
// the result is exactly that of re-testing every pixel until a full iteration changes nothing.
class Thinner {
 public:
  void Reset(int width, int height) {
    stride_ = width + 2;
    grid_.assign(static_cast<size_t>(stride_) * (height + 2), 0);
    queued_.assign(grid_.size(), 0);
    offsets_ = {1, -stride_ + 1, -stride_, -stride_ - 1, -1, stride_ - 1, stride_, stride_ + 1};
  }

  int PaddedIndex(int x, int y) const { return (y + 1) * stride_ + (x + 1); }
  std::vector<uint8_t>& grid() { return grid_; }

  // Thins the set `pixels` (padded indices, already set to 1 in grid()). On return grid() holds
  // the thinned set.
  void Thin(std::span<const int> pixels) {
    const ThinningTables& tables = Tables();
    // A pixel whose 8 neighbours are all set is never deletable; it is queued once one of them
    // goes.
    for (int s = 0; s < 2; ++s) queue_[s].clear();
    for (int p : pixels) {
      if (Code(p) == 255) continue;
      queued_[p] = 3;
      queue_[0].push_back(p);
      queue_[1].push_back(p);
    }
    while (!queue_[0].empty() || !queue_[1].empty()) {
      for (int s = 0; s < 2; ++s) {
        deleted_.clear();
        const uint8_t bit = static_cast<uint8_t>(1 << s);
        for (int p : queue_[s]) {
          queued_[p] &= static_cast<uint8_t>(~bit);
          if (grid_[p] == 0) continue;
          if (tables.deletable[s][Code(p)]) deleted_.push_back(p);
        }
        queue_[s].clear();
        for (int p : deleted_) grid_[p] = 0;
        for (int p : deleted_) {
          for (int offset : offsets_) {
            const int q = p + offset;
            if (grid_[q] == 0) continue;
            for (int t = 0; t < 2; ++t) {
              const uint8_t tbit = static_cast<uint8_t>(1 << t);
              if ((queued_[q] & tbit) == 0) {
                queued_[q] |= tbit;
                queue_[t].push_back(q);
              }
            }
          }
        }
      }
    }
  }

 private:
  int Code(int p) const {
    int code = 0;
    for (int i = 0; i < 8; ++i) code |= (grid_[p + offsets_[i]] != 0 ? 1 : 0) << i;
    return code;
  }

  int stride_ = 0;
  std::vector<uint8_t> grid_;
  std::vector<uint8_t> queued_;  // bit s: waiting in queue_[s]
  std::array<std::vector<int>, 2> queue_;
  std::vector<int> deleted_;
  std::array<int, 8> offsets_{};
};

// ---------------------------------------------------------------------------------------------
// Matching.

struct Offset {
  int dx = 0, dy = 0, d2 = 0;
};

// The offsets within the tolerance, nearest first (ties by dy, then dx), and the number of
// distinct squared distances among them.
std::vector<Offset> OffsetsWithin(double max_dist_px, int* num_levels) {
  const double limit = max_dist_px * max_dist_px * (1.0 + kToleranceSlack);
  const int radius = static_cast<int>(std::floor(std::sqrt(limit)));
  std::vector<Offset> offsets;
  for (int dy = -radius; dy <= radius; ++dy) {
    for (int dx = -radius; dx <= radius; ++dx) {
      const int d2 = dx * dx + dy * dy;
      if (static_cast<double>(d2) <= limit) offsets.push_back({dx, dy, d2});
    }
  }
  std::sort(offsets.begin(), offsets.end(), [](const Offset& a, const Offset& b) {
    if (a.d2 != b.d2) return a.d2 < b.d2;
    if (a.dy != b.dy) return a.dy < b.dy;
    return a.dx < b.dx;
  });
  int levels = 0;
  for (size_t i = 0; i < offsets.size(); ++i) {
    if (i == 0 || offsets[i].d2 != offsets[i - 1].d2) ++levels;
  }
  *num_levels = levels;
  return offsets;
}

// The pairs within the tolerance between candidate predicted pixels and one truth map, as rows
// (one per candidate pixel with at least one pair) of truth ids, and for each truth id its
// rows; both lists sorted nearest first.
struct PairGraph {
  int num_truth = 0;
  int num_levels = 0;
  std::vector<int32_t> row_of;     // per image pixel: its row, or -1
  std::vector<int32_t> row_pixel;  // per row: its image pixel
  std::vector<int32_t> row_begin;  // rows + 1 entries
  std::vector<int32_t> edge_truth;
  std::vector<uint16_t> edge_level;
  std::vector<int32_t> truth_begin;  // num_truth + 1 entries
  std::vector<int32_t> slot_row;     // per truth-side slot: the row
  std::vector<int32_t> slot_edge;    // per truth-side slot: the row-side pair index
  std::vector<int32_t> edge_slot;    // per row-side pair: its truth-side slot

  int num_rows() const { return static_cast<int>(row_pixel.size()); }
};

// `candidate` flags the image pixels that may be predicted; `truth` lists truth pixels (image
// indices, raster order).
PairGraph BuildPairGraph(const std::vector<uint8_t>& candidate, const std::vector<int>& truth,
                         int width, int height, const std::vector<Offset>& offsets,
                         int num_levels) {
  PairGraph graph;
  graph.num_truth = static_cast<int>(truth.size());
  graph.num_levels = num_levels;
  const size_t num_pixels = static_cast<size_t>(width) * height;
  std::vector<int32_t> degree(num_pixels, 0);
  graph.truth_begin.assign(graph.num_truth + 1, 0);
  // Offset-major order visits each pixel's and each truth pixel's pairs nearest first. For a
  // pair (p, j) the truth pixel is at p + offset, so p = j - offset.
  auto for_each_pair = [&](auto&& visit) {
    uint16_t level = 0;
    for (size_t o = 0; o < offsets.size(); ++o) {
      if (o > 0 && offsets[o].d2 != offsets[o - 1].d2) ++level;
      const int dx = offsets[o].dx;
      const int dy = offsets[o].dy;
      for (int j = 0; j < graph.num_truth; ++j) {
        const int tx = truth[j] % width;
        const int ty = truth[j] / width;
        const int px = tx - dx;
        const int py = ty - dy;
        if (px < 0 || px >= width || py < 0 || py >= height) continue;
        const int p = py * width + px;
        if (candidate[p] == 0) continue;
        visit(p, j, level);
      }
    }
  };
  for_each_pair([&](int p, int j, uint16_t) {
    ++degree[p];
    ++graph.truth_begin[j + 1];
  });
  for (int j = 0; j < graph.num_truth; ++j) graph.truth_begin[j + 1] += graph.truth_begin[j];
  graph.row_of.assign(num_pixels, -1);
  graph.row_begin.push_back(0);
  for (size_t p = 0; p < num_pixels; ++p) {
    if (degree[p] == 0) continue;
    graph.row_of[p] = static_cast<int32_t>(graph.row_pixel.size());
    graph.row_pixel.push_back(static_cast<int32_t>(p));
    graph.row_begin.push_back(graph.row_begin.back() + degree[p]);
  }
  graph.edge_truth.resize(graph.row_begin.back());
  graph.edge_level.resize(graph.row_begin.back());
  graph.slot_row.resize(graph.row_begin.back());
  graph.slot_edge.resize(graph.row_begin.back());
  graph.edge_slot.resize(graph.row_begin.back());
  std::vector<int32_t> fill(graph.row_begin.begin(), graph.row_begin.end() - 1);
  std::vector<int32_t> truth_fill(graph.truth_begin.begin(), graph.truth_begin.end() - 1);
  for_each_pair([&](int p, int j, uint16_t level) {
    const int32_t row = graph.row_of[p];
    const int32_t e = fill[row]++;
    graph.edge_truth[e] = j;
    graph.edge_level[e] = level;
    const int32_t slot = truth_fill[j]++;
    graph.slot_row[slot] = row;
    graph.slot_edge[slot] = e;
    graph.edge_slot[e] = slot;
  });
  return graph;
}

// A maximum matching between a changing set of rows of a PairGraph (the predicted pixels at
// the current threshold) and all its truth ids, kept maximum across Remove / Insert batches.
//
// Why one augmenting-path search per changed vertex suffices (Berge: a matching is maximum iff
// no augmenting path exists). Start from a maximum matching M.
//  * Removing rows frees their partners. An augmenting path w.r.t. the reduced matching that
//    ended at a truth pixel already free in M would avoid every freed pixel and so augment M
//    itself; hence only the freed truth pixels need a search (backwards, towards a free row).
//  * Inserting a free row v: an augmenting path cannot pass through v (its inner rows are
//    matched), so any path not starting at v already existed; only v needs a search.
//  * By the lemma behind Kuhn's algorithm, a vertex with no augmenting path keeps having none
//    after augmentations elsewhere, so each vertex is searched once. Within a batch the
//    vertices a failed search reached are "dead" (a closed alternating region without free
//    vertices, untouched by later augmenting paths) and later searches skip them.
//  * When a batch inserts more rows than there are free truth pixels, one backward search
//    from every free truth pixel is cheaper, and equally exact (Kuhn's algorithm run from the
//    truth side, from whatever matching is at hand).
// Searches are depth-first and iterative (paths can be thousands of pixels long); forward ones
// follow each row's pairs nearest first, backward ones a truth pixel's rows in the set in
// whatever order joining and leaving left them.
class SweepMatcher {
 public:
  explicit SweepMatcher(PairGraph graph)
      : graph_(std::move(graph)),
        in_set_(graph_.num_rows(), 0),
        match_l_(graph_.num_rows(), -1),
        match_r_(graph_.num_truth, -1),
        it_l_(graph_.num_rows(), 0),
        it_r_(graph_.num_truth, 0),
        seen_l_(graph_.num_rows(), 0),
        seen_r_(graph_.num_truth, 0),
        dead_l_(graph_.num_rows(), 0),
        dead_r_(graph_.num_truth, 0),
        set_count_(graph_.num_truth, 0) {
    for (int32_t j = 0; j < graph_.num_truth; ++j) {
      if (graph_.truth_begin[j + 1] > graph_.truth_begin[j]) active_truth_.push_back(j);
    }
  }

  const PairGraph& graph() const { return graph_; }

  // Takes a row of the set out of it; true when it was matched (its partner is re-tried by
  // Update).
  bool Remove(int32_t row) {
    SetOut(row);
    const int32_t j = match_l_[row];
    if (j < 0) return false;
    match_l_[row] = -1;
    match_r_[j] = -1;
    --matched_;
    freed_.push_back(j);
    return true;
  }

  // Queues a row that is not in the set; it joins at the next Update, after the removed rows'
  // partners were re-tried (so those searches run on the reduced set, as the argument needs).
  void Insert(int32_t row) { pending_.push_back(row); }

  // Restores maximality after a batch of Removes, then Inserts. Appends to `newly_matched` the
  // rows that went from unmatched to matched.
  void Update(std::vector<int32_t>* newly_matched) {
    const int64_t free_truth = static_cast<int64_t>(active_truth_.size()) - matched_;
    if (static_cast<int64_t>(pending_.size()) > free_truth) {
      // Many more new rows than free truth pixels (a dense map in a saturated band): Kuhn's
      // algorithm from the truth side instead, one backward search per free truth pixel,
      // which is exact from any starting matching.
      freed_.clear();
      for (int32_t row : pending_) SetIn(row);
      pending_.clear();
      ++batch_;
      for (int32_t j : active_truth_) {
        if (match_r_[j] >= 0) continue;
        const int32_t row = AugmentFromTruth(j);
        if (row >= 0) {
          ++matched_;
          newly_matched->push_back(row);
        }
      }
      return;
    }
    ++batch_;
    for (int32_t j : freed_) {
      if (match_r_[j] >= 0) continue;
      const int32_t row = AugmentFromTruth(j);
      if (row >= 0) {
        ++matched_;
        newly_matched->push_back(row);
      }
    }
    freed_.clear();
    ++batch_;
    for (int32_t row : pending_) SetIn(row);
    for (int32_t row : pending_) {
      if (in_set_[row] == 0 || match_l_[row] >= 0) continue;
      if (AugmentFromRow(row)) {
        ++matched_;
        newly_matched->push_back(row);
      }
    }
    pending_.clear();
  }

  int64_t matched() const { return matched_; }

 private:
  int32_t RowBegin(int32_t row) const { return graph_.row_begin[row]; }
  int32_t SetEnd(int32_t j) const { return graph_.truth_begin[j] + set_count_[j]; }

  // Each truth pixel's slots hold its rows in the set first (set_count_ of them), so backward
  // searches never scan rows outside the set; joining or leaving is a swap per pair.
  void SwapSlots(int32_t a, int32_t b) {
    std::swap(graph_.slot_row[a], graph_.slot_row[b]);
    std::swap(graph_.slot_edge[a], graph_.slot_edge[b]);
    graph_.edge_slot[graph_.slot_edge[a]] = a;
    graph_.edge_slot[graph_.slot_edge[b]] = b;
  }
  void SetIn(int32_t row) {
    in_set_[row] = 1;
    for (int32_t e = RowBegin(row); e < RowEnd(row); ++e) {
      const int32_t j = graph_.edge_truth[e];
      SwapSlots(graph_.edge_slot[e], SetEnd(j));
      ++set_count_[j];
    }
  }
  void SetOut(int32_t row) {
    in_set_[row] = 0;
    for (int32_t e = RowBegin(row); e < RowEnd(row); ++e) {
      const int32_t j = graph_.edge_truth[e];
      --set_count_[j];
      SwapSlots(graph_.edge_slot[e], SetEnd(j));
    }
  }
  int32_t RowEnd(int32_t row) const { return graph_.row_begin[row + 1]; }

  // Forward search from the free row `root` to a free truth pixel.
  bool AugmentFromRow(int32_t root) {
    ++search_;
    touched_.clear();
    stack_.clear();
    stack_.push_back(root);
    it_l_[root] = RowBegin(root);
    while (!stack_.empty()) {
      const int32_t u = stack_.back();
      if (it_l_[u] == RowEnd(u)) {
        stack_.pop_back();
        continue;
      }
      const int32_t j = graph_.edge_truth[it_l_[u]++];
      if (seen_r_[j] == search_ || dead_r_[j] == batch_) continue;
      seen_r_[j] = search_;
      touched_.push_back(j);
      const int32_t w = match_r_[j];
      if (w < 0) {
        // Each row on the stack took the pair just before its iterator.
        for (size_t k = stack_.size(); k-- > 0;) {
          const int32_t uk = stack_[k];
          const int32_t jk = graph_.edge_truth[it_l_[uk] - 1];
          match_l_[uk] = jk;
          match_r_[jk] = uk;
        }
        return true;
      }
      it_l_[w] = RowBegin(w);
      stack_.push_back(w);
    }
    for (int32_t j : touched_) dead_r_[j] = batch_;
    return false;
  }

  // Backward search from the free truth pixel `root` to a free row in the set; returns that
  // row, or -1.
  int32_t AugmentFromTruth(int32_t root) {
    ++search_;
    touched_.clear();
    stack_.clear();
    stack_.push_back(root);
    it_r_[root] = graph_.truth_begin[root];
    while (!stack_.empty()) {
      const int32_t j = stack_.back();
      if (it_r_[j] == SetEnd(j)) {
        stack_.pop_back();
        continue;
      }
      const int32_t w = graph_.slot_row[it_r_[j]++];
      if (seen_l_[w] == search_ || dead_l_[w] == batch_) continue;
      seen_l_[w] = search_;
      touched_.push_back(w);
      const int32_t next = match_l_[w];
      if (next < 0) {
        // Truth pixel stack_[k] took the row just before its iterator; the rows on the path
        // move to the truth pixel below them on the stack.
        for (size_t k = stack_.size(); k-- > 0;) {
          const int32_t jk = stack_[k];
          const int32_t wk = graph_.slot_row[it_r_[jk] - 1];
          match_l_[wk] = jk;
          match_r_[jk] = wk;
        }
        return w;
      }
      it_r_[next] = graph_.truth_begin[next];
      stack_.push_back(next);
    }
    for (int32_t w : touched_) dead_l_[w] = batch_;
    return -1;
  }

  PairGraph graph_;  // its slot order changes as rows join and leave
  std::vector<uint8_t> in_set_;
  std::vector<int32_t> match_l_, match_r_;
  std::vector<int32_t> it_l_, it_r_;
  std::vector<uint32_t> seen_l_, seen_r_, dead_l_, dead_r_;
  std::vector<int32_t> set_count_;
  std::vector<int32_t> active_truth_;  // truth ids with at least one pair
  std::vector<int32_t> stack_, touched_, freed_, pending_;
  uint32_t search_ = 0;
  uint32_t batch_ = 0;
  int64_t matched_ = 0;
};

// Maximum-cardinality matching of a set of rows of a PairGraph: greedy nearest-first, then
// Hopcroft-Karp phases until no augmenting path is left. Scratch is reused across calls.
class Matcher {
 public:
  // Matches rows[u] (left vertex u) against the graph's truth ids. Returns the matching size;
  // left_match()[u] and right_match()[j] give the partners (-1 = unmatched).
  int64_t Match(const PairGraph& graph, std::span<const int32_t> rows) {
    const int num_left = static_cast<int>(rows.size());
    begin_.resize(num_left);
    end_.resize(num_left);
    for (int u = 0; u < num_left; ++u) {
      begin_[u] = graph.row_begin[rows[u]];
      end_[u] = graph.row_begin[rows[u] + 1];
    }
    match_l_.assign(num_left, -1);
    match_r_.assign(graph.num_truth, -1);
    int64_t matched = Greedy(graph, num_left);
    while (matched < num_left && matched < graph.num_truth && Layer(graph, num_left)) {
      it_.assign(begin_.begin(), begin_.end());
      for (int u = 0; u < num_left; ++u) {
        if (match_l_[u] < 0 && dist_[u] == 0 && Augment(graph, u)) ++matched;
      }
    }
    return matched;
  }

  const std::vector<int32_t>& left_match() const { return match_l_; }
  const std::vector<int32_t>& right_match() const { return match_r_; }

 private:
  // Takes the pairs in order of increasing distance (counting sort by level), each when both
  // ends are still free.
  int64_t Greedy(const PairGraph& graph, int num_left) {
    level_start_.assign(graph.num_levels + 1, 0);
    for (int u = 0; u < num_left; ++u) {
      for (int32_t e = begin_[u]; e < end_[u]; ++e) ++level_start_[graph.edge_level[e] + 1];
    }
    for (int l = 0; l < graph.num_levels; ++l) level_start_[l + 1] += level_start_[l];
    pairs_.resize(level_start_.back());
    level_fill_.assign(level_start_.begin(), level_start_.end() - 1);
    for (int u = 0; u < num_left; ++u) {
      for (int32_t e = begin_[u]; e < end_[u]; ++e) {
        pairs_[level_fill_[graph.edge_level[e]]++] = {u, graph.edge_truth[e]};
      }
    }
    int64_t matched = 0;
    for (const auto& [u, j] : pairs_) {
      if (match_l_[u] < 0 && match_r_[j] < 0) {
        match_l_[u] = j;
        match_r_[j] = u;
        ++matched;
      }
    }
    return matched;
  }

  // Breadth-first layers from the free left vertices; true when a free truth pixel is reached.
  bool Layer(const PairGraph& graph, int num_left) {
    dist_.assign(num_left, kUnreached);
    queue_.clear();
    for (int u = 0; u < num_left; ++u) {
      if (match_l_[u] < 0) {
        dist_[u] = 0;
        queue_.push_back(u);
      }
    }
    bool reached_free = false;
    for (size_t head = 0; head < queue_.size(); ++head) {
      const int u = queue_[head];
      for (int32_t e = begin_[u]; e < end_[u]; ++e) {
        const int w = match_r_[graph.edge_truth[e]];
        if (w < 0) {
          reached_free = true;
        } else if (dist_[w] == kUnreached) {
          dist_[w] = dist_[u] + 1;
          queue_.push_back(w);
        }
      }
    }
    return reached_free;
  }

  // Depth-first search along the layers from the free vertex `root`, without recursion (paths
  // can be thousands of pixels long). On success the path is flipped.
  bool Augment(const PairGraph& graph, int root) {
    stack_.clear();
    stack_.push_back(root);
    while (!stack_.empty()) {
      const int u = stack_.back();
      if (it_[u] == end_[u]) {
        dist_[u] = kUnreached;
        stack_.pop_back();
        continue;
      }
      const int j = graph.edge_truth[it_[u]++];
      const int w = match_r_[j];
      if (w < 0) {
        // Each vertex on the stack took the edge just before its iterator.
        for (size_t k = stack_.size(); k-- > 0;) {
          const int uk = stack_[k];
          const int jk = graph.edge_truth[it_[uk] - 1];
          match_l_[uk] = jk;
          match_r_[jk] = uk;
        }
        return true;
      }
      if (dist_[w] == dist_[u] + 1) stack_.push_back(w);
    }
    return false;
  }

  std::vector<int32_t> begin_, end_, it_, match_l_, match_r_, dist_;
  std::vector<int> queue_, stack_;
  std::vector<int32_t> level_start_, level_fill_;
  std::vector<std::pair<int32_t, int32_t>> pairs_;
};

double Ratio(int64_t count, int64_t total, double when_empty) {
  return total == 0 ? when_empty : static_cast<double>(count) / static_cast<double>(total);
}

double FMeasure(double p, double r) { return p + r > 0.0 ? 2.0 * p * r / (p + r) : 0.0; }

std::vector<int> NonzeroPixels(const cv::Mat& mask) {
  std::vector<int> pixels;
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* row = mask.ptr<uint8_t>(y);
    for (int x = 0; x < mask.cols; ++x) {
      if (row[x] != 0) pixels.push_back(y * mask.cols + x);
    }
  }
  return pixels;
}

// BSDS's Area_PR; see the header.
double BsdsAveragePrecision(const std::vector<int64_t>& cnt_r, const std::vector<int64_t>& sum_r,
                            const std::vector<int64_t>& cnt_p,
                            const std::vector<int64_t>& sum_p) {
  std::vector<std::pair<double, double>> curve;  // (R, P), first occurrence of each R
  for (size_t k = 0; k < cnt_r.size(); ++k) {
    const double r = Ratio(cnt_r[k], sum_r[k], 0.0);
    const double p = Ratio(cnt_p[k], sum_p[k], 0.0);
    const bool seen = std::any_of(curve.begin(), curve.end(),
                                  [r](const auto& point) { return point.first == r; });
    if (!seen) curve.emplace_back(r, p);
  }
  if (curve.size() < 2) return 0.0;
  std::sort(curve.begin(), curve.end());
  double sum = 0.0;
  for (int i = 0; i <= 100; ++i) {
    const double r = i / 100.0;
    if (r < curve.front().first || r > curve.back().first) continue;
    auto hi = std::lower_bound(curve.begin(), curve.end(), std::make_pair(r, -1.0));
    if (hi->first == r) {
      sum += hi->second;
      continue;
    }
    auto lo = hi - 1;
    const double a = (r - lo->first) / (hi->first - lo->first);
    sum += lo->second + a * (hi->second - lo->second);
  }
  return sum * 0.01;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

Status BoundaryBenchmarkOptions::Check() const {
  if (!(std::isfinite(max_dist) && max_dist > 0.0 && max_dist <= 0.05)) {
    return Status::InvalidArgument("max_dist: " + std::to_string(max_dist) +
                                   " is not in (0, 0.05]");
  }
  if (num_thresholds < 1 || num_thresholds > 10000) {
    return Status::InvalidArgument("num_thresholds: " + std::to_string(num_thresholds) +
                                   " is not in [1, 10000]");
  }
  return Status::OK();
}

Status BoundaryScoreOptions::Check() const { return Status::OK(); }

std::vector<double> BoundaryThresholds(int num_thresholds) {
  std::vector<double> thresholds;
  for (int k = 1; k <= num_thresholds; ++k) {
    thresholds.push_back(static_cast<double>(k) / static_cast<double>(num_thresholds + 1));
  }
  return thresholds;
}

StatusOr<BoundaryCounts> CountBoundaryMatches(const cv::Mat& prediction,
                                              std::span<const cv::Mat> truths,
                                              const cv::Mat& evaluated,
                                              const BoundaryBenchmarkOptions& options) {
  HS_RETURN_IF_ERROR(options.Check().WithContext("options"));
  if (prediction.empty()) return Status::InvalidArgument("prediction: empty");
  if (prediction.type() != CV_32FC1) {
    return Status::InvalidArgument("prediction: must be CV_32FC1");
  }
  const cv::Size size = prediction.size();
  if (truths.empty()) return Status::InvalidArgument("truth: no truth map given");
  for (size_t i = 0; i < truths.size(); ++i) {
    const std::string name = truths.size() == 1 ? "truth" : "truth " + std::to_string(i);
    HS_RETURN_IF_ERROR(CheckMask(truths[i], name, size));
  }
  if (!evaluated.empty()) HS_RETURN_IF_ERROR(CheckMask(evaluated, "evaluated", size));

  const int width = size.width;
  const int height = size.height;
  const std::vector<double> thresholds = BoundaryThresholds(options.num_thresholds);

  // Each pixel's level: how many thresholds it is predicted at (float(t) <= v). `ranked` lists
  // the pixels of level >= 1 by decreasing level, raster order within a level, so the pixels
  // predicted at threshold index k are its first level_start[k + 1] entries.
  std::vector<float> float_thresholds;
  for (double t : thresholds) float_thresholds.push_back(static_cast<float>(t));
  const int num_levels_of_value = static_cast<int>(thresholds.size());
  std::vector<uint16_t> level_of(static_cast<size_t>(width) * height, 0);
  std::vector<int64_t> level_count(num_levels_of_value + 2, 0);
  for (int y = 0; y < height; ++y) {
    const float* row = prediction.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const float v = row[x];
      if (!(std::isfinite(v) && v >= 0.0f && v <= 1.0f)) {
        return Status::InvalidArgument("prediction: value " + std::to_string(v) + " at " +
                                       PixelName(x, y) + " is not in [0, 1]");
      }
      const int level = static_cast<int>(
          std::upper_bound(float_thresholds.begin(), float_thresholds.end(), v) -
          float_thresholds.begin());
      level_of[static_cast<size_t>(y) * width + x] = static_cast<uint16_t>(level);
      ++level_count[level];
    }
  }
  // level_start[k]: where the pixels of level >= k end in `ranked` (levels high to low).
  std::vector<size_t> level_start(num_levels_of_value + 2, 0);
  for (int level = num_levels_of_value; level >= 1; --level) {
    level_start[level] = level_start[level + 1] + static_cast<size_t>(level_count[level]);
  }
  std::vector<int> ranked(level_start[1]);
  {
    std::vector<size_t> fill(num_levels_of_value + 2, 0);
    for (int level = num_levels_of_value; level >= 1; --level) {
      fill[level] = level_start[level + 1];
    }
    for (size_t p = 0; p < level_of.size(); ++p) {
      if (level_of[p] > 0) ranked[fill[level_of[p]]++] = static_cast<int>(p);
    }
  }

  const size_t num_pixels = static_cast<size_t>(width) * height;
  std::vector<uint8_t> candidate(num_pixels, 0);
  for (int p : ranked) {
    if (evaluated.empty() || evaluated.at<uint8_t>(p / width, p % width) != 0) candidate[p] = 1;
  }

  const double diagonal = std::sqrt(static_cast<double>(width) * width +
                                    static_cast<double>(height) * height);
  int num_levels = 0;
  const std::vector<Offset> offsets = OffsetsWithin(options.max_dist * diagonal, &num_levels);
  std::vector<SweepMatcher> matchers;
  matchers.reserve(truths.size());
  int64_t truth_total = 0;
  for (const cv::Mat& truth : truths) {
    const std::vector<int> truth_pixels = NonzeroPixels(truth);
    truth_total += static_cast<int64_t>(truth_pixels.size());
    matchers.emplace_back(
        BuildPairGraph(candidate, truth_pixels, width, height, offsets, num_levels));
  }

  BoundaryCounts counts;
  counts.options = options;
  counts.thresholds = thresholds;
  const size_t num_thresholds = thresholds.size();
  counts.matched_truth.assign(num_thresholds, 0);
  counts.truth_pixels.assign(num_thresholds, truth_total);
  counts.matched_predicted.assign(num_thresholds, 0);
  counts.predicted_pixels.assign(num_thresholds, 0);
  counts.num_images = 1;

  // Thresholds from high to low: each step mostly adds pixels, and the matchers carry their
  // maximum matchings over, touching only what changed.
  Thinner thinner;
  if (options.thin) thinner.Reset(width, height);
  std::vector<uint8_t> member(num_pixels, 0);    // in the current predicted set
  std::vector<uint8_t> incoming(num_pixels, 0);  // in the next one
  std::vector<uint16_t> truths_matched(num_pixels, 0);  // truth maps matching the pixel
  int64_t union_matched = 0;
  std::vector<int> padded;   // the pixels above the threshold, on the thinning grid
  std::vector<int> current;  // the predicted set (after thinning and masking)
  std::vector<int> next;
  std::vector<int32_t> newly_matched;
  if (options.thin) {
    padded.reserve(ranked.size());
    current.reserve(ranked.size());
    next.reserve(ranked.size());
  }

  auto insert = [&](int p) {
    for (size_t g = 0; g < matchers.size(); ++g) {
      const int32_t row = matchers[g].graph().row_of[p];
      if (row >= 0) matchers[g].Insert(row);
    }
  };
  size_t num_above = 0;
  int64_t num_predicted = 0;  // without thinning the sets are nested: a running count
  for (size_t k = num_thresholds; k-- > 0;) {
    const size_t previous_above = num_above;
    num_above = level_start[k + 1];
    if (num_above == previous_above && k + 1 < num_thresholds) {
      // No pixel has this level: the same set as at the threshold above, so the same counts.
      counts.predicted_pixels[k] = counts.predicted_pixels[k + 1];
      counts.matched_truth[k] = counts.matched_truth[k + 1];
      counts.matched_predicted[k] = counts.matched_predicted[k + 1];
      continue;
    }
    if (options.thin) {
      std::vector<uint8_t>& grid = thinner.grid();
      padded.clear();
      for (size_t i = 0; i < num_above; ++i) {
        const int p = ranked[i];
        const int q = thinner.PaddedIndex(p % width, p / width);
        grid[q] = 1;
        padded.push_back(q);
      }
      thinner.Thin(padded);
      next.clear();
      for (size_t i = 0; i < num_above; ++i) {
        const int p = ranked[i];
        if (grid[padded[i]] != 0 && candidate[p] != 0) next.push_back(p);
        grid[padded[i]] = 0;
      }
      counts.predicted_pixels[k] = static_cast<int64_t>(next.size());
      for (int p : next) incoming[p] = 1;
      for (int p : current) {
        if (incoming[p] != 0) continue;
        member[p] = 0;
        for (size_t g = 0; g < matchers.size(); ++g) {
          const int32_t row = matchers[g].graph().row_of[p];
          if (row >= 0 && matchers[g].Remove(row) && --truths_matched[p] == 0) --union_matched;
        }
      }
      for (int p : next) {
        incoming[p] = 0;
        if (member[p] != 0) continue;
        member[p] = 1;
        insert(p);
      }
      std::swap(current, next);
    } else {
      for (size_t i = previous_above; i < num_above; ++i) {
        const int p = ranked[i];
        if (candidate[p] == 0) continue;
        ++num_predicted;
        insert(p);
      }
      counts.predicted_pixels[k] = num_predicted;
    }
    for (size_t g = 0; g < matchers.size(); ++g) {
      newly_matched.clear();
      matchers[g].Update(&newly_matched);
      for (int32_t row : newly_matched) {
        if (truths_matched[matchers[g].graph().row_pixel[row]]++ == 0) ++union_matched;
      }
      counts.matched_truth[k] += matchers[g].matched();
    }
    counts.matched_predicted[k] = union_matched;
  }

  // OIS: this image's first best threshold by its own F.
  size_t best = 0;
  double best_f = -1.0;
  for (size_t k = 0; k < num_thresholds; ++k) {
    const double p = Ratio(counts.matched_predicted[k], counts.predicted_pixels[k], 1.0);
    const double r = Ratio(counts.matched_truth[k], counts.truth_pixels[k], 1.0);
    const double f = FMeasure(p, r);
    if (f > best_f) {
      best_f = f;
      best = k;
    }
  }
  counts.ois_matched_truth = counts.matched_truth[best];
  counts.ois_truth_pixels = counts.truth_pixels[best];
  counts.ois_matched_predicted = counts.matched_predicted[best];
  counts.ois_predicted_pixels = counts.predicted_pixels[best];
  return counts;
}

Status BoundaryCounts::Accumulate(const cv::Mat& prediction, const cv::Mat& truth,
                                  const cv::Mat& evaluated,
                                  const BoundaryBenchmarkOptions& options) {
  return Accumulate(prediction, std::span<const cv::Mat>(&truth, 1), evaluated, options);
}

Status BoundaryCounts::Accumulate(const cv::Mat& prediction, std::span<const cv::Mat> truths,
                                  const cv::Mat& evaluated,
                                  const BoundaryBenchmarkOptions& options) {
  if (num_images > 0 && !(options == this->options)) {
    return Status::InvalidArgument(
        "options: differ from those of the images accumulated so far");
  }
  HS_ASSIGN_OR_RETURN(BoundaryCounts image,
                      CountBoundaryMatches(prediction, truths, evaluated, options));
  return Add(image);
}

Status BoundaryCounts::Add(const BoundaryCounts& other) {
  if (other.num_images == 0) return Status::OK();
  if (num_images == 0) {
    *this = other;
    return Status::OK();
  }
  if (!(other.options == options) || other.thresholds != thresholds) {
    return Status::InvalidArgument("counts: evaluated with different options");
  }
  const size_t n = thresholds.size();
  if (other.matched_truth.size() != n || other.truth_pixels.size() != n ||
      other.matched_predicted.size() != n || other.predicted_pixels.size() != n) {
    return Status::InvalidArgument("counts: per-threshold vectors differ in length");
  }
  for (size_t k = 0; k < n; ++k) {
    matched_truth[k] += other.matched_truth[k];
    truth_pixels[k] += other.truth_pixels[k];
    matched_predicted[k] += other.matched_predicted[k];
    predicted_pixels[k] += other.predicted_pixels[k];
  }
  ois_matched_truth += other.ois_matched_truth;
  ois_truth_pixels += other.ois_truth_pixels;
  ois_matched_predicted += other.ois_matched_predicted;
  ois_predicted_pixels += other.ois_predicted_pixels;
  num_images += other.num_images;
  return Status::OK();
}

BoundaryScores ScoreBoundaries(const BoundaryCounts& counts,
                               const BoundaryScoreOptions& options) {
  BoundaryScores scores;
  const size_t n = std::min({counts.thresholds.size(), counts.matched_truth.size(),
                             counts.truth_pixels.size(), counts.matched_predicted.size(),
                             counts.predicted_pixels.size()});
  if (n == 0) return scores;
  for (size_t k = 0; k < n; ++k) {
    const double p = Ratio(counts.matched_predicted[k], counts.predicted_pixels[k], 1.0);
    const double r = Ratio(counts.matched_truth[k], counts.truth_pixels[k], 1.0);
    scores.thresholds.push_back(counts.thresholds[k]);
    scores.precision.push_back(p);
    scores.recall.push_back(r);
    scores.f.push_back(FMeasure(p, r));
  }

  // ODS, as BSDS's maxF: strict improvement only, so the lowest best threshold wins.
  scores.ods_threshold = scores.thresholds[0];
  scores.ods_precision = scores.precision[0];
  scores.ods_recall = scores.recall[0];
  scores.ods_f = scores.f[0];
  constexpr int kSteps = 100;  // MATLAB's linspace(0, 1)
  for (size_t k = 1; k < n; ++k) {
    for (int s = 0; s < kSteps; ++s) {
      if (!options.interpolate && s != kSteps - 1) continue;
      const double d = static_cast<double>(s) / (kSteps - 1);
      const double t = scores.thresholds[k] * d + scores.thresholds[k - 1] * (1.0 - d);
      const double r = scores.recall[k] * d + scores.recall[k - 1] * (1.0 - d);
      const double p = scores.precision[k] * d + scores.precision[k - 1] * (1.0 - d);
      const double f = FMeasure(p, r);
      if (f > scores.ods_f) {
        scores.ods_f = f;
        scores.ods_threshold = t;
        scores.ods_precision = p;
        scores.ods_recall = r;
      }
    }
  }

  if (counts.num_images > 0) {
    scores.ois_precision =
        Ratio(counts.ois_matched_predicted, counts.ois_predicted_pixels, 1.0);
    scores.ois_recall = Ratio(counts.ois_matched_truth, counts.ois_truth_pixels, 1.0);
    scores.ois_f = FMeasure(scores.ois_precision, scores.ois_recall);
  }

  // The monotone envelope's area, sampled at recall 0.01..1.00.
  double area = 0.0;
  for (int i = 1; i <= 100; ++i) {
    const double r = i / 100.0;
    double envelope = 0.0;
    for (size_t k = 0; k < n; ++k) {
      if (scores.recall[k] >= r - 1e-12) envelope = std::max(envelope, scores.precision[k]);
    }
    area += envelope;
  }
  scores.ap = area * 0.01;
  scores.ap_bsds = BsdsAveragePrecision(counts.matched_truth, counts.truth_pixels,
                                        counts.matched_predicted, counts.predicted_pixels);
  return scores;
}

StatusOr<PixelCorrespondence> CorrespondBoundaryPixels(const cv::Mat& predicted,
                                                       const cv::Mat& truth,
                                                       double max_dist_px) {
  if (predicted.empty()) return Status::InvalidArgument("predicted: empty");
  if (predicted.type() != CV_8UC1) return Status::InvalidArgument("predicted: must be CV_8UC1");
  HS_RETURN_IF_ERROR(CheckMask(truth, "truth", predicted.size()));
  if (!(std::isfinite(max_dist_px) && max_dist_px >= 0.0 && max_dist_px <= 1000.0)) {
    return Status::InvalidArgument("max_dist_px: " + std::to_string(max_dist_px) +
                                   " is not in [0, 1000]");
  }
  const int width = predicted.cols;
  const int height = predicted.rows;
  const std::vector<int> predicted_pixels = NonzeroPixels(predicted);
  const std::vector<int> truth_pixels = NonzeroPixels(truth);
  std::vector<uint8_t> candidate(static_cast<size_t>(width) * height, 0);
  for (int p : predicted_pixels) candidate[p] = 1;
  int num_levels = 0;
  const std::vector<Offset> offsets = OffsetsWithin(max_dist_px, &num_levels);
  const PairGraph graph =
      BuildPairGraph(candidate, truth_pixels, width, height, offsets, num_levels);

  PixelCorrespondence out;
  out.matched_predicted = cv::Mat::zeros(predicted.size(), CV_8UC1);
  out.matched_truth = cv::Mat::zeros(predicted.size(), CV_8UC1);
  std::vector<int32_t> rows;
  std::vector<int> row_pixel;
  for (int p : predicted_pixels) {
    if (graph.row_of[p] >= 0) {
      rows.push_back(graph.row_of[p]);
      row_pixel.push_back(p);
    }
  }
  if (rows.empty()) return out;
  Matcher matcher;
  out.num_matched = matcher.Match(graph, rows);
  const std::vector<int32_t>& left = matcher.left_match();
  for (size_t u = 0; u < rows.size(); ++u) {
    if (left[u] < 0) continue;
    const int p = row_pixel[u];
    const int j = truth_pixels[left[u]];
    out.matched_predicted.at<uint8_t>(p / width, p % width) = 255;
    out.matched_truth.at<uint8_t>(j / width, j % width) = 255;
  }
  return out;
}

StatusOr<cv::Mat> ThinBoundaries(const cv::Mat& binary) {
  if (binary.empty()) return Status::InvalidArgument("binary: empty");
  if (binary.type() != CV_8UC1) return Status::InvalidArgument("binary: must be CV_8UC1");
  Thinner thinner;
  thinner.Reset(binary.cols, binary.rows);
  std::vector<int> pixels;
  for (int y = 0; y < binary.rows; ++y) {
    const uint8_t* row = binary.ptr<uint8_t>(y);
    for (int x = 0; x < binary.cols; ++x) {
      if (row[x] == 0) continue;
      const int q = thinner.PaddedIndex(x, y);
      thinner.grid()[q] = 1;
      pixels.push_back(q);
    }
  }
  thinner.Thin(pixels);
  cv::Mat out = cv::Mat::zeros(binary.size(), CV_8UC1);
  for (int y = 0; y < binary.rows; ++y) {
    uint8_t* row = out.ptr<uint8_t>(y);
    for (int x = 0; x < binary.cols; ++x) {
      if (thinner.grid()[thinner.PaddedIndex(x, y)] != 0) row[x] = 255;
    }
  }
  return out;
}

namespace {

template <typename Label>
cv::Mat LabelBoundaries(const cv::Mat& labels, std::optional<int64_t> ignore_label) {
  cv::Mat out = cv::Mat::zeros(labels.size(), CV_8UC1);
  auto differs = [&](int64_t a, int64_t b) {
    if (a == b) return false;
    return !(ignore_label.has_value() && (a == *ignore_label || b == *ignore_label));
  };
  for (int y = 0; y < labels.rows; ++y) {
    const Label* row = labels.ptr<Label>(y);
    const Label* below = y + 1 < labels.rows ? labels.ptr<Label>(y + 1) : nullptr;
    uint8_t* out_row = out.ptr<uint8_t>(y);
    for (int x = 0; x < labels.cols; ++x) {
      const int64_t here = row[x];
      const bool right = x + 1 < labels.cols && differs(here, row[x + 1]);
      const bool down = below != nullptr && differs(here, below[x]);
      if (right || down) out_row[x] = 255;
    }
  }
  return out;
}

}  // namespace

StatusOr<cv::Mat> BoundariesOfLabels(const cv::Mat& labels, std::optional<int64_t> ignore_label) {
  if (labels.empty()) return Status::InvalidArgument("labels: empty");
  if (labels.type() == CV_16UC1) return LabelBoundaries<uint16_t>(labels, ignore_label);
  if (labels.type() == CV_32SC1) return LabelBoundaries<int32_t>(labels, ignore_label);
  return Status::InvalidArgument("labels: must be CV_16UC1 or CV_32SC1");
}

StatusOr<cv::Mat> DepthDiscontinuities(const cv::Mat& depth, double relative_jump) {
  if (depth.empty()) return Status::InvalidArgument("depth: empty");
  if (depth.type() != CV_32FC1) return Status::InvalidArgument("depth: must be CV_32FC1");
  if (!(std::isfinite(relative_jump) && relative_jump > 0.0)) {
    return Status::InvalidArgument("relative_jump: " + std::to_string(relative_jump) +
                                   " must be finite and > 0");
  }
  for (int y = 0; y < depth.rows; ++y) {
    const float* row = depth.ptr<float>(y);
    for (int x = 0; x < depth.cols; ++x) {
      if (row[x] < 0.0f) {
        return Status::InvalidArgument("depth: negative value " + std::to_string(row[x]) +
                                       " at " + PixelName(x, y));
      }
    }
  }
  auto valid = [](float z) { return std::isfinite(z) && z > 0.0f; };
  cv::Mat out = cv::Mat::zeros(depth.size(), CV_8UC1);
  constexpr std::array<std::pair<int, int>, 4> kNeighbours = {
      std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}};
  for (int y = 0; y < depth.rows; ++y) {
    const float* row = depth.ptr<float>(y);
    uint8_t* out_row = out.ptr<uint8_t>(y);
    for (int x = 0; x < depth.cols; ++x) {
      const float z = row[x];
      if (!valid(z)) continue;
      const double limit = static_cast<double>(z) * (1.0 + relative_jump);
      for (const auto& [dx, dy] : kNeighbours) {
        const int nx = x + dx;
        const int ny = y + dy;
        if (nx < 0 || nx >= depth.cols || ny < 0 || ny >= depth.rows) continue;
        const float zn = depth.at<float>(ny, nx);
        if (valid(zn) && static_cast<double>(zn) > limit) {
          out_row[x] = 255;
          break;
        }
      }
    }
  }
  return out;
}

}  // namespace hs
