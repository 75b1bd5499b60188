// The published figures of Lin, Fidler and Urtasun, "Holistic Scene Understanding for 3D Object
// Detection with RGBD cameras" (ICCV 2013), on NYUv2's test split (654 frames), that the report
// shows beside ours in the columns labelled "paper (NYUv2)". Table 1 and the unaries' figures
// travel inside the stored metrics (crf_evaluation.cc, unary_evaluation.cc); this file holds
// those of Fig. 4, Table 2 and Table 3, as the paper prints them (../shared/REFERENCE.md). A
// figure the paper does not give is absent (nullopt, shown as "-").
// Thread-safety: immutable data.
#pragma once

#include <optional>
#include <string_view>
#include <vector>

namespace hs::report {

// Fig. 4: base recall of the ranked candidates with NMS at K (a fraction), where known.
std::optional<double> PaperRecallNms(int k);

// Table 2: precision, recall and F1 (fractions) at K = 8, 15, 30 or 50 of a candidates
// configuration (our names: "seg.", "seg.+geo.", "seg.+geo.+rank", "+scene-object", "all") or of
// the paper's context-free reference kPaperDpm (DPM run per class, its detections sorted by
// score across classes and the top K kept; not a configuration of ours: our context-free row is
// "baseline"). Recall is the release's, times the base recall at K.
inline constexpr std::string_view kPaperDpm = "DPM";
struct PaperDetection {
  std::optional<double> precision, recall, f1;
};
PaperDetection PaperTable2(std::string_view configuration, int k);
// Table 2's "MILP" row: the same five configurations by another inference, without a K (no DPM
// figure). Empty figures for any other name.
PaperDetection PaperTable2Milp(std::string_view configuration);
// The Ks of Table 2, ascending.
std::vector<int> PaperTable2Ks();

// Table 3, CPMC-nms candidates at K = 15: per class (our names, configs/classes/nyu21.pbtxt) the
// test sample count m and, per configuration (the five above), F1 * m / m_max (a fraction; the
// paper prints no plain per-class F1).
inline constexpr int kPaperTable3K = 15;
struct PaperClassF1 {
  std::optional<int> count;
  std::optional<double> reweighted_f1;
};
PaperClassF1 PaperTable3(std::string_view class_name, std::string_view configuration);
// Table 3's "overall" row: the F1 over all classes pooled (neither the sum nor the mean of the
// reweighted column), per configuration; and its m, every class's together (3050).
std::optional<double> PaperTable3Overall(std::string_view configuration);
inline constexpr int kPaperTable3OverallCount = 3050;

// The configurations of Tables 2 and 3, in the paper's column order.
const std::vector<std::string_view>& PaperConfigurations();

}  // namespace hs::report
