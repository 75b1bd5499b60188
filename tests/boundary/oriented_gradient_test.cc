// Tests for ComputeOrientedGradients and MaxOverOrientations: step edges at 0, 45, 90 and 135
// degrees (peak orientation, position and height), flat regions, holes in the valid mask,
// histogram smoothing, determinism, input errors, and a timing printout at the working
// resolution (printed, never asserted). Thread-safety: single-threaded.
#include "lib/boundary/oriented_gradient.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "lib/core/rng.h"

namespace hs {
namespace {

constexpr int kWidth = 160;
constexpr int kHeight = 120;

// A two-bin image: bin 1 where inside(x, y), else bin 0.
BinnedChannel TwoRegions(const std::function<bool(int, int)>& inside, int width = kWidth,
                         int height = kHeight) {
  BinnedChannel c;
  c.num_bins = 2;
  c.bins = cv::Mat::zeros(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) c.bins.at<uint8_t>(y, x) = inside(x, y) ? 1 : 0;
  }
  return c;
}

float At(const cv::Mat& m, int x, int y) { return m.at<float>(y, x); }

bool BitIdentical(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  for (int y = 0; y < a.rows; ++y) {
    if (std::memcmp(a.ptr(y), b.ptr(y), a.cols * a.elemSize()) != 0) return false;
  }
  return true;
}

TEST(OrientedGradient, AngleConvention) {
  EXPECT_DOUBLE_EQ(OrientationAngle(0, 8), 0.0);
  EXPECT_DOUBLE_EQ(OrientationAngle(4, 8), std::numbers::pi / 2);
  EXPECT_DOUBLE_EQ(OrientationAngle(2, 8), std::numbers::pi / 4);
}

// A vertical step between columns 79 and 80: at the vertical orientation (o = 4 of 8) the two
// halves are disjoint, so chi2 is exactly 1 on both columns beside the step (integer counts,
// one division each), and the max over orientations peaks there at o = 4.
TEST(OrientedGradient, VerticalStepEdge) {
  const int edge = 80;
  const BinnedChannel c = TwoRegions([&](int x, int) { return x >= edge; });
  OrientedGradientOptions options;
  auto og = ComputeOrientedGradients(c, options);
  ASSERT_TRUE(og.ok()) << og.status().ToString();
  ASSERT_EQ(og->responses.size(), 3u);
  for (size_t s = 0; s < og->responses.size(); ++s) {
    const int r = og->radii[s];
    auto max = MaxOverOrientations(og->responses[s]);
    ASSERT_TRUE(max.ok());
    const int y = kHeight / 2;
    int best_x = 0;
    for (int x = 0; x < kWidth; ++x) {
      if (At(max->value, x, y) > At(max->value, best_x, y)) best_x = x;
    }
    EXPECT_NEAR(best_x, edge, 1) << "r=" << r;
    EXPECT_NEAR(At(max->value, edge, y), 1.0f, 1e-6f) << "r=" << r;
    EXPECT_NEAR(At(max->value, edge - 1, y), 1.0f, 1e-6f) << "r=" << r;
    EXPECT_EQ(max->orientation.at<uint8_t>(y, edge), 4) << "r=" << r;
    // The horizontal orientation sees the same mixture in both halves.
    EXPECT_NEAR(At(og->responses[s][0], edge, y), 0.0f, 1e-6f) << "r=" << r;
    // Beyond the boxes' reach (r sqrt 2 at 45 degrees, plus the staircase) both halves are
    // pure and equal at every orientation: exactly 0.
    for (int x = 0; x < kWidth; ++x) {
      if (std::abs(x - edge) > r * std::sqrt(2.0) + 2 && std::abs(x - (edge - 1)) > r * std::sqrt(2.0) + 2) {
        ASSERT_EQ(At(max->value, x, y), 0.0f) << "r=" << r << " x=" << x;
      }
    }
  }
}

// Horizontal, 45-degree (rising to the right: along x + y = const) and 135-degree (along
// x - y = const) steps. Along a diagonal the rotated boxes are digital staircases, so a few of
// their pixels can fall across the edge: the peak must be within 1 px of the line and above
// 0.9 (exactly 1 for the axis-aligned case), and its orientation must be the edge's.
TEST(OrientedGradient, HorizontalAndDiagonalStepEdges) {
  struct Case {
    const char* name;
    std::function<bool(int, int)> inside;
    std::function<double(int, int)> signed_distance;  // to the edge line, pixels
    int orientation;
    float min_peak;
  };
  const double s2 = std::sqrt(2.0);
  const std::vector<Case> cases = {
      {"horizontal", [](int, int y) { return y >= 60; },
       [](int, int y) { return y - 59.5; }, 0, 1.0f - 1e-6f},
      {"45deg", [](int x, int y) { return x + y >= 140; },
       [&](int x, int y) { return (x + y - 139.5) / s2; }, 2, 0.9f},
      {"135deg", [](int x, int y) { return x - y >= 20; },
       [&](int x, int y) { return (x - y - 19.5) / s2; }, 6, 0.9f},
  };
  for (const Case& k : cases) {
    const BinnedChannel c = TwoRegions(k.inside);
    auto og = ComputeOrientedGradients(c, {});
    ASSERT_TRUE(og.ok());
    for (size_t s = 0; s < og->responses.size(); ++s) {
      const int r = og->radii[s];
      auto max = MaxOverOrientations(og->responses[s]);
      ASSERT_TRUE(max.ok());
      // Sample pixels well inside the image (away from its border, where halves are clipped).
      float peak = 0.0f;
      int peak_x = 0, peak_y = 0;
      for (int y = 30; y < 90; ++y) {
        for (int x = 50; x < 110; ++x) {
          const double d = k.signed_distance(x, y);
          if (std::abs(d) <= 1.0) {
            // The edge's orientation attains the max. At r = 3 a 7 x 3 box turned by 22.5
            // degrees moves its ends by ~1 px, the size of the staircase, so there the edge's
            // orientation may trail a neighbour by one pixel of 21 on the wrong side (~0.1).
            const float slack = r <= 3 ? 0.1f : 0.0f;
            EXPECT_GE(At(og->responses[s][k.orientation], x, y), At(max->value, x, y) - slack)
                << k.name << " r=" << r << " at " << x << "," << y;
            if (At(max->value, x, y) > peak) {
              peak = At(max->value, x, y);
              peak_x = x;
              peak_y = y;
            }
          }
          if (std::abs(d) > r * s2 + 2.0) {
            ASSERT_EQ(At(max->value, x, y), 0.0f) << k.name << " r=" << r;
          }
        }
      }
      EXPECT_GE(peak, k.min_peak) << k.name << " r=" << r;
      EXPECT_LE(std::abs(k.signed_distance(peak_x, peak_y)), 1.0) << k.name << " r=" << r;
      // Along a line crossing the edge, the maximum is at the edge (+-1 px).
      float best = -1.0f;
      double best_d = 0.0;
      for (int t = -25; t <= 25; ++t) {
        const int x = 80 + (k.orientation == 0 ? 0 : t);
        const int y = 60 + (k.orientation == 0 ? t : (k.orientation == 2 ? t : -t));
        if (At(max->value, x, y) > best) {
          best = At(max->value, x, y);
          best_d = k.signed_distance(x, y);
        }
      }
      EXPECT_LE(std::abs(best_d), 1.0) << k.name << " r=" << r;
    }
  }
}

TEST(OrientedGradient, FlatChannelIsZeroEverywhere) {
  BinnedChannel c;
  c.num_bins = 16;
  c.bins = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(7));
  c.smoothing_sigma_bins = 2.0;
  auto og = ComputeOrientedGradients(c, {});
  ASSERT_TRUE(og.ok());
  for (const auto& scale : og->responses) {
    for (const cv::Mat& m : scale) EXPECT_EQ(cv::countNonZero(m), 0);
  }
}

// A uniform channel with a rectangular hole: the hole is excluded from both halves, so no
// response anywhere, including along the hole's border and inside it. Bound 1e-6: the result
// is exactly 0 (every half holds one bin), the bound only allows for float formatting.
TEST(OrientedGradient, HoleInUniformChannelGivesNoResponse) {
  BinnedChannel c;
  c.num_bins = 8;
  c.bins = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(3));
  c.valid = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(1));
  c.valid(cv::Rect(50, 40, 40, 30)).setTo(0);
  c.bins(cv::Rect(50, 40, 40, 30)).setTo(0);  // values under the hole must not matter
  auto og = ComputeOrientedGradients(c, {});
  ASSERT_TRUE(og.ok());
  for (const auto& scale : og->responses) {
    for (const cv::Mat& m : scale) {
      double max_value = 0.0;
      cv::minMaxLoc(m, nullptr, &max_value);
      EXPECT_LE(max_value, 1e-6);
    }
  }
}

// A band of missing pixels narrower than the boxes between two different regions still gives
// an edge at its centre (each half is compared by its valid part).
TEST(OrientedGradient, EdgeAcrossNarrowHole) {
  BinnedChannel c = TwoRegions([](int x, int) { return x >= 80; });
  c.valid = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(1));
  c.valid(cv::Rect(78, 0, 4, kHeight)).setTo(0);
  OrientedGradientOptions options;
  options.radii = {8};
  auto og = ComputeOrientedGradients(c, options);
  ASSERT_TRUE(og.ok());
  EXPECT_NEAR(At(og->responses[0][4], 80, 60), 1.0f, 1e-6f);
  EXPECT_NEAR(At(og->responses[0][4], 79, 60), 1.0f, 1e-6f);
}

// With smoothing, a step between neighbouring bins gives less than a step between far bins;
// far apart (beyond 6 sigma) the smoothed histograms are still disjoint.
TEST(OrientedGradient, HistogramSmoothingSoftensNearbyBins) {
  auto step = [](int left, int right, double sigma) {
    BinnedChannel c;
    c.num_bins = 25;
    c.smoothing_sigma_bins = sigma;
    c.bins = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(left));
    c.bins(cv::Rect(80, 0, kWidth - 80, kHeight)).setTo(right);
    OrientedGradientOptions options;
    options.radii = {5};
    auto og = ComputeOrientedGradients(c, options);
    EXPECT_TRUE(og.ok());
    return At(og->responses[0][4], 80, 60);
  };
  EXPECT_NEAR(step(10, 11, 0.0), 1.0f, 1e-6f);
  const float near = step(10, 11, 2.5);
  EXPECT_GT(near, 0.0f);
  EXPECT_LT(near, 0.2f);
  // 20 bins apart at sigma 2.5: kernels (3 sigma = 8 bins) do not overlap. Weights are integer
  // multiples of 1/256, so the distance is exactly 1.
  EXPECT_NEAR(step(2, 22, 2.5), 1.0f, 1e-6f);
  // Smoothing can be switched off by the options.
  BinnedChannel c;
  c.num_bins = 25;
  c.smoothing_sigma_bins = 2.5;
  c.bins = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(10));
  c.bins(cv::Rect(80, 0, kWidth - 80, kHeight)).setTo(11);
  OrientedGradientOptions options;
  options.radii = {5};
  options.smooth_histograms = false;
  auto og = ComputeOrientedGradients(c, options);
  ASSERT_TRUE(og.ok());
  EXPECT_NEAR(At(og->responses[0][4], 80, 60), 1.0f, 1e-6f);
}

BinnedChannel RandomBlobs(int width, int height, int num_bins, uint64_t seed) {
  // Piecewise-constant regions (a coarse random grid, upsampled) plus per-pixel noise bins, so
  // every code path (sparse and dense bins, many orientations) is exercised.
  Rng rng(seed);
  BinnedChannel c;
  c.num_bins = num_bins;
  c.bins.create(height, width, CV_8UC1);
  cv::Mat coarse(height / 16 + 1, width / 16 + 1, CV_8UC1);
  for (int y = 0; y < coarse.rows; ++y) {
    for (int x = 0; x < coarse.cols; ++x) {
      coarse.at<uint8_t>(y, x) = static_cast<uint8_t>(rng.UniformInt(num_bins));
    }
  }
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const bool noise = rng.Bernoulli(0.2);
      c.bins.at<uint8_t>(y, x) = noise ? static_cast<uint8_t>(rng.UniformInt(num_bins))
                                       : coarse.at<uint8_t>(y / 16, x / 16);
    }
  }
  return c;
}

TEST(OrientedGradient, DeterministicAndInRange) {
  BinnedChannel c = RandomBlobs(97, 83, 20, 5);  // odd sizes: centre rounding both ways
  c.smoothing_sigma_bins = 1.5;
  c.valid = cv::Mat(c.bins.size(), CV_8UC1, cv::Scalar(1));
  c.valid(cv::Rect(10, 20, 15, 9)).setTo(0);
  auto a = ComputeOrientedGradients(c, {});
  auto b = ComputeOrientedGradients(c, {});
  ASSERT_TRUE(a.ok() && b.ok());
  // A reused workspace and output, after a call on a different channel and size.
  OrientedGradientWorkspace workspace;
  OrientedGradients reused;
  ASSERT_TRUE(ComputeOrientedGradients(RandomBlobs(64, 50, 7, 2), {}, workspace, &reused).ok());
  ASSERT_TRUE(ComputeOrientedGradients(c, {}, workspace, &reused).ok());
  for (size_t s = 0; s < a->responses.size(); ++s) {
    for (size_t o = 0; o < a->responses[s].size(); ++o) {
      const cv::Mat& m = a->responses[s][o];
      EXPECT_TRUE(BitIdentical(m, b->responses[s][o]));
      EXPECT_TRUE(BitIdentical(m, reused.responses[s][o]));
      double lo = 0.0, hi = 0.0;
      cv::minMaxLoc(m, &lo, &hi);
      EXPECT_GE(lo, 0.0);
      EXPECT_LE(hi, 1.0);
      EXPECT_GT(hi, 0.1);
      EXPECT_EQ(cv::checkRange(m), true);
    }
  }
}

// Brute force on a small image at the axis-aligned orientations, where the rotated boxes are
// the plain boxes: the box histograms, normalisation and chi2 must match to float rounding
// (1e-5 relative to values <= 1: the fast path sums 16-bit counts, the reference doubles).
TEST(OrientedGradient, MatchesBruteForceAtAxisOrientations) {
  BinnedChannel c = RandomBlobs(40, 30, 6, 11);
  c.valid = cv::Mat(c.bins.size(), CV_8UC1, cv::Scalar(1));
  c.valid(cv::Rect(5, 5, 6, 4)).setTo(0);
  OrientedGradientOptions options;
  options.num_orientations = 4;
  options.radii = {2, 4};
  auto og = ComputeOrientedGradients(c, options);
  ASSERT_TRUE(og.ok());
  for (size_t s = 0; s < options.radii.size(); ++s) {
    const int r = options.radii[s];
    for (int o : {0, 2}) {
      for (int y = 0; y < c.bins.rows; ++y) {
        for (int x = 0; x < c.bins.cols; ++x) {
          std::vector<double> g(6, 0.0), h(6, 0.0);
          double ng = 0, nh = 0;
          for (int across = 1; across <= r; ++across) {
            for (int along = -r; along <= r; ++along) {
              // o = 0: halves above and below; o = 2: halves left and right (which is g and
              // which is h does not matter: chi2 is symmetric).
              const int gx = o == 0 ? x + along : x + across, gy = o == 0 ? y - across : y + along;
              const int hx = o == 0 ? x + along : x - across, hy = o == 0 ? y + across : y + along;
              auto add = [&](int px, int py, std::vector<double>& hist, double& n) {
                if (px < 0 || py < 0 || px >= c.bins.cols || py >= c.bins.rows) return;
                if (c.valid.at<uint8_t>(py, px) == 0) return;
                hist[c.bins.at<uint8_t>(py, px)] += 1;
                n += 1;
              };
              add(gx, gy, g, ng);
              add(hx, hy, h, nh);
            }
          }
          double expected = 0.0;
          const double min_count = std::ceil(0.25 * r * (2 * r + 1) - 1e-9);
          if (ng >= min_count && nh >= min_count) {
            for (int b = 0; b < 6; ++b) {
              const double p = g[b] / ng, q = h[b] / nh;
              if (p + q > 0) expected += 0.5 * (p - q) * (p - q) / (p + q);
            }
          }
          ASSERT_NEAR(At(og->responses[s][o], x, y), expected, 1e-5)
              << "r=" << r << " o=" << o << " at " << x << "," << y;
        }
      }
    }
  }
}

TEST(OrientedGradient, RejectsBadInput) {
  BinnedChannel good;
  good.num_bins = 4;
  good.bins = cv::Mat::zeros(20, 20, CV_8UC1);
  auto expect_invalid = [](const BinnedChannel& c, const OrientedGradientOptions& o,
                           const std::string& field) {
    auto r = ComputeOrientedGradients(c, o);
    ASSERT_FALSE(r.ok()) << field;
    EXPECT_TRUE(r.status().IsInvalidArgument()) << r.status().ToString();
    EXPECT_NE(r.status().message().find(field), std::string::npos) << r.status().ToString();
  };
  {
    BinnedChannel c = good;
    c.bins = cv::Mat::zeros(20, 20, CV_16UC1);
    expect_invalid(c, {}, "channel.bins");
  }
  {
    BinnedChannel c = good;
    c.bins = cv::Mat();
    expect_invalid(c, {}, "channel.bins");
  }
  {
    BinnedChannel c = good;
    c.bins.at<uint8_t>(3, 4) = 4;
    expect_invalid(c, {}, "channel.bins: value 4 at (4, 3)");
  }
  {
    BinnedChannel c = good;
    c.num_bins = 0;
    expect_invalid(c, {}, "channel.num_bins");
    c.num_bins = 256;
    expect_invalid(c, {}, "channel.num_bins");
  }
  {
    BinnedChannel c = good;
    c.valid = cv::Mat::ones(20, 21, CV_8UC1);
    expect_invalid(c, {}, "channel.valid");
    c.valid = cv::Mat::ones(20, 20, CV_32FC1);
    expect_invalid(c, {}, "channel.valid");
  }
  {
    BinnedChannel c = good;
    c.smoothing_sigma_bins = -1.0;
    expect_invalid(c, {}, "channel.smoothing_sigma_bins");
  }
  OrientedGradientOptions o;
  o.num_orientations = 0;
  expect_invalid(good, o, "options: num_orientations");
  o = {};
  o.radii = {};
  expect_invalid(good, o, "options: radii");
  o.radii = {3, 0};
  expect_invalid(good, o, "options: radii[1]");
  o.radii = {181};
  expect_invalid(good, o, "options: radii[0]");
  o = {};
  o.min_valid_fraction = 0.0;
  expect_invalid(good, o, "options: min_valid_fraction");

  auto m = MaxOverOrientations({});
  EXPECT_TRUE(m.status().IsInvalidArgument());
  m = MaxOverOrientations({cv::Mat::zeros(3, 3, CV_32FC1), cv::Mat::zeros(3, 4, CV_32FC1)});
  EXPECT_TRUE(m.status().IsInvalidArgument());
  EXPECT_NE(m.status().message().find("per_orientation[1]"), std::string::npos);
}

// Timing at the working resolution, printed for the record (never asserted: the machine is
// shared). Worst case: 32 bins of fine texture everywhere, so no bin can be skipped; typical:
// 25 coherent bins with gPb's L smoothing.
TEST(OrientedGradient, TimingPrintout) {
  struct Case {
    const char* name;
    BinnedChannel channel;
  };
  std::vector<Case> cases;
  {
    Rng rng(3);
    BinnedChannel c;
    c.num_bins = 32;
    c.bins.create(240, 320, CV_8UC1);
    for (int y = 0; y < 240; ++y) {
      for (int x = 0; x < 320; ++x) c.bins.at<uint8_t>(y, x) = static_cast<uint8_t>(rng.UniformInt(32));
    }
    cases.push_back({"32 bins, uniform noise (worst case)", c});
  }
  {
    BinnedChannel c;
    c.num_bins = 25;
    c.smoothing_sigma_bins = 2.5;
    c.bins.create(240, 320, CV_8UC1);
    for (int y = 0; y < 240; ++y) {
      for (int x = 0; x < 320; ++x) {
        const double v = 12 + 6 * std::sin(x * 0.05) + 5 * std::cos(y * 0.07 + x * 0.01);
        c.bins.at<uint8_t>(y, x) = static_cast<uint8_t>(std::clamp(v, 0.0, 24.0));
      }
    }
    cases.push_back({"25 bins, smooth shading, sigma 2.5", c});
  }
  for (const Case& k : cases) {
    // Fresh: a new workspace and new output images each call (first touches of fresh pages
    // included). Reused: one workspace and one output kept across calls, as a stage would.
    double fresh_ms = 1e9, reused_ms = 1e9;
    OrientedGradientWorkspace workspace;
    OrientedGradients out;
    for (int rep = 0; rep < 5; ++rep) {
      auto t0 = std::chrono::steady_clock::now();
      auto og = ComputeOrientedGradients(k.channel, {});
      auto t1 = std::chrono::steady_clock::now();
      ASSERT_TRUE(og.ok());
      fresh_ms = std::min(fresh_ms, std::chrono::duration<double, std::milli>(t1 - t0).count());
      t0 = std::chrono::steady_clock::now();
      ASSERT_TRUE(ComputeOrientedGradients(k.channel, {}, workspace, &out).ok());
      t1 = std::chrono::steady_clock::now();
      reused_ms = std::min(reused_ms, std::chrono::duration<double, std::milli>(t1 - t0).count());
    }
    std::printf("[ timing ] 320x240, 8 orientations, radii {3,6,12}, %s: %.1f ms reused, "
                "%.1f ms fresh\n",
                k.name, reused_ms, fresh_ms);
  }
}

}  // namespace
}  // namespace hs
