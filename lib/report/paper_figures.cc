// The paper's published figures; see paper_figures.h.
#include "lib/report/paper_figures.h"

#include <array>

namespace hs::report {
namespace {

// The figures below are percentages, transcribed as the paper prints them (Tables 2 and 3 of Lin,
// Fidler and Urtasun, ICCV 2013, as ../shared/REFERENCE.md quotes them); the accessors return
// fractions.

// Table 2 prints each cell as recall / precision / F1; the fields keep that order.
struct Table2Entry {
  std::string_view configuration;
  int k;  // 0: the MILP row
  double recall, precision, f1;
};

constexpr int kMilp = 0;
constexpr std::array<Table2Entry, 29> kTable2 = {{
    {"seg.", kMilp, 31.41, 6.75, 11.11},
    {"seg.+geo.", kMilp, 14.25, 40.90, 21.13},
    {"seg.+geo.+rank", kMilp, 15.09, 39.90, 21.90},
    {"+scene-object", kMilp, 15.21, 41.00, 22.19},
    {"all", kMilp, 15.18, 41.92, 22.3},
    {kPaperDpm, 8, 38.22, 4.47, 8.01},
    {"seg.", 8, 25.76, 33.13, 28.98},
    {"seg.+geo.", 8, 25.53, 37.02, 30.22},
    {"seg.+geo.+rank", 8, 32.14, 38.82, 35.17},
    {"+scene-object", 8, 32.79, 37.96, 35.18},
    {"all", 8, 31.67, 39.68, 35.23},
    {kPaperDpm, 15, 40.47, 3.56, 6.54},
    {"seg.", 15, 29.11, 27.59, 28.33},
    {"seg.+geo.", 15, 30.69, 28.30, 29.44},
    {"seg.+geo.+rank", 15, 35.57, 34.29, 34.92},
    {"+scene-object", 15, 36.03, 33.93, 34.95},
    {"all", 15, 34.19, 37.04, 35.56},
    {kPaperDpm, 30, 44.52, 2.62, 4.96},
    {"seg.", 30, 32.02, 20.25, 24.81},
    {"seg.+geo.", 30, 33.48, 20.70, 25.58},
    {"seg.+geo.+rank", 30, 38.29, 28.30, 32.54},
    {"+scene-object", 30, 39.56, 27.67, 32.57},
    {"all", 30, 30.19, 36.68, 33.10},
    {kPaperDpm, 50, 48.71, 1.75, 3.37},
    {"seg.", 50, 27.59, 16.82, 20.90},
    {"seg.+geo.", 50, 28.74, 17.52, 21.77},
    {"seg.+geo.+rank", 50, 33.83, 27.41, 30.28},
    {"+scene-object", 50, 35.47, 26.33, 30.22},
    {"all", 50, 32.16, 27.80, 29.82},
}};

// Table 3: m, then the reweighted F1 of seg., seg.+geo., seg.+geo.+rank, +scene-object, all.
struct Table3Entry {
  std::string_view class_name;
  int count;
  std::array<double, 5> reweighted_f1;
};

constexpr std::array<Table3Entry, 21> kTable3 = {{
    {"mantel", 12, {0.0, 0.0, 0.0, 0.0, 0.0}},
    {"counter", 137, {6.7, 7.4, 11.2, 9.7, 10.9}},
    {"toilet", 30, {1.7, 1.5, 2.6, 2.4, 2.6}},
    {"sink", 55, {2.7, 2.9, 3.4, 3.8, 4.0}},
    {"bathtub", 24, {0.2, 0.2, 0.3, 0.3, 0.3}},
    {"bed", 153, {10.6, 11.6, 16.6, 15.6, 16.7}},
    {"headboard", 32, {0.9, 1.0, 1.3, 1.3, 1.3}},
    {"table", 341, {14.6, 14.7, 19.1, 19.7, 20.8}},
    {"shelf", 237, {12.3, 13.0, 18.2, 17.6, 18.7}},
    {"cabinet", 566, {27.8, 30.7, 44.3, 41.9, 44.5}},
    {"sofa", 213, {11.8, 12.5, 18.4, 17.9, 18.6}},
    {"chair", 519, {27.9, 29.1, 39.4, 37.2, 40.3}},
    {"chest", 135, {4.1, 4.0, 7.7, 8.1, 8.0}},
    {"refrigerator", 42, {0.4, 0.6, 1.2, 1.5, 1.4}},
    {"oven", 31, {0.6, 0.5, 0.6, 0.9, 0.9}},
    {"microwave", 39, {0.9, 0.7, 2.1, 1.4, 1.8}},
    {"blinds", 154, {8.5, 8.9, 14.0, 13.5, 13.9}},
    {"curtain", 139, {7.4, 8.0, 11.7, 11.0, 11.5}},
    {"board", 53, {1.6, 1.8, 2.4, 2.6, 2.8}},
    {"monitor", 113, {4.5, 4.8, 8.8, 8.2, 9.0}},
    {"printer", 25, {0.5, 0.5, 0.0, 0.7, 1.0}},
}};
constexpr std::array<double, 5> kTable3Overall = {28.22, 29.25, 34.78, 34.94, 35.04};

constexpr std::array<std::string_view, 5> kConfigurations = {
    "seg.", "seg.+geo.", "seg.+geo.+rank", "+scene-object", "all"};

// The column of `configuration` in Table 3's rows, or -1.
int ConfigurationIndex(std::string_view configuration) {
  for (size_t i = 0; i < kConfigurations.size(); ++i)
    if (kConfigurations[i] == configuration) return static_cast<int>(i);
  return -1;
}

PaperDetection Find(std::string_view configuration, int k) {
  for (const Table2Entry& e : kTable2)
    if (e.configuration == configuration && e.k == k)
      return {e.precision / 100, e.recall / 100, e.f1 / 100};
  return {};
}

}  // namespace

std::optional<double> PaperRecallNms(int k) {
  // Fig. 4's two reference points, as lib/pipeline/evaluate.cc's recall plot marks them
  // ("paper (NYUv2, NMS)"): 0.43 at K = 8 and 0.75 at K = 50.
  if (k == 8) return 0.43;
  if (k == 50) return 0.75;
  return std::nullopt;
}

PaperDetection PaperTable2(std::string_view configuration, int k) {
  return k == kMilp ? PaperDetection{} : Find(configuration, k);
}

PaperDetection PaperTable2Milp(std::string_view configuration) {
  return Find(configuration, kMilp);
}

std::vector<int> PaperTable2Ks() { return {8, 15, 30, 50}; }

PaperClassF1 PaperTable3(std::string_view class_name, std::string_view configuration) {
  const int c = ConfigurationIndex(configuration);
  for (const Table3Entry& e : kTable3)
    if (e.class_name == class_name)
      return {e.count, c >= 0 ? std::optional<double>(e.reweighted_f1[c] / 100) : std::nullopt};
  return {};
}

std::optional<double> PaperTable3Overall(std::string_view configuration) {
  const int c = ConfigurationIndex(configuration);
  if (c < 0) return std::nullopt;
  return kTable3Overall[c] / 100;
}

const std::vector<std::string_view>& PaperConfigurations() {
  static const std::vector<std::string_view> names(kConfigurations.begin(), kConfigurations.end());
  return names;
}

}  // namespace hs::report
