// hs-report over a tiny real experiment: 12 synthetic frames (6 train) run once per process
// through every stage to the CRF's scores (configured cheaply, as unary_stages_test does, with the
// boundaries at 160x120; about 20 s on 2 cores), every
// applicable evaluation stored, then the report built from the store. Checked: the HTML holds
// every table and plot with our figures as stored and the paper's beside them, names are escaped
// (an experiment and a CRF configuration named with HTML's special characters), the Markdown
// holds the same tables and references figure files that are written; a second experiment whose
// CRF evaluations are not stored stands beside the first with "not evaluated: run ..." lines;
// the hs-report executable writes the page (into test-output/report/, which
// report_browser_test renders next) and fails with one clear line on a missing experiment file
// or store.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <google/protobuf/text_format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "lib/core/proto_text.h"
#include "lib/eval/detection.h"
#include "lib/pipeline/boundary_stage.h"
#include "lib/pipeline/crf_stage.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/descriptor_stage.h"
#include "lib/pipeline/features_stage.h"
#include "lib/pipeline/gt_cuboids_stage.h"
#include "lib/pipeline/layout_stage.h"
#include "lib/pipeline/metrics_stage.h"
#include "lib/pipeline/proposal_stage.h"
#include "lib/pipeline/superpixel_stage.h"
#include "lib/pipeline/synth_job.h"
#include "lib/pipeline/unary_models_stage.h"
#include "lib/report/html.h"
#include "lib/report/markdown.h"
#include "lib/report/paper_figures.h"
#include "lib/report/report.h"
#include "tests/pipeline/stage_test_util.h"
#include "tests/store/test_util.h"

namespace hs {
namespace {

const std::string kRepo = HS_SOURCE_DIR;
constexpr int kFrames = 12;
constexpr int kTrainFrames = 6;
// Names with HTML's special characters: they must reach the page escaped.
const std::string kExperimentName = "tiny <\"demo\"> & co";
const std::string kOddConfiguration = "seg. & geo. <ctx>";

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

holiscene::ExperimentConfig TinyExperiment(const std::string& dir) {
  holiscene::ExperimentConfig e;
  e.set_name(kExperimentName);
  e.set_description("hs-report's test: 12 synthetic frames");
  e.mutable_dataset()->set_source(holiscene::DatasetConfig::NYUV2);
  e.mutable_dataset()->set_path(dir + "/synth/nyu_depth_v2_labeled.mat");
  e.mutable_gt_cuboids()->set_class_map(kRepo + "/configs/classes/nyu21.pbtxt");
  e.mutable_eval()->set_split("test");
  e.mutable_eval()->set_synth_truth(dir + "/synth/truth.pb");
  holiscene::BoundaryConfig& b = *e.mutable_boundaries();
  b.set_num_eigenvectors(0);
  b.set_downsample(4);  // 160x120: a quarter of the boundary work, enough for a report
  b.set_train_frames(2);
  b.set_samples_per_frame(400);
  holiscene::ProposalsConfig& p = *e.mutable_proposals();
  p.set_grid(3);
  p.set_num_lambdas(8);
  p.set_max_proposals(80);
  e.mutable_ranker()->set_max_samples(400);
  e.mutable_ranker()->set_cv_samples(200);
  e.mutable_candidates();
  e.mutable_superpixels();
  e.mutable_descriptors()->set_train_frames(3);
  holiscene::UnaryModelsConfig& u = *e.mutable_unary_models();
  u.set_folds(3);
  u.set_segmentation_samples(3000);
  u.set_max_rows(600);
  u.set_cv_rows(300);
  u.set_min_scene_frames(2);
  e.mutable_features();
  holiscene::CrfConfig& crf = *e.mutable_crf();
  auto add = [&](const std::string& name, const std::string& on, std::vector<std::string> ps) {
    holiscene::CrfConfiguration* c = crf.add_configurations();
    c->set_name(name);
    c->set_on(on);
    for (const auto& x : ps) c->add_potentials(x);
  };
  add(kOddConfiguration, "truth", {"segmentation", "geometry"});
  add("all combined", "truth", {"scene", "segmentation", "geometry", "scene-object",
                                "object-object", "close-to", "on-top-of"});
  add("all", "candidates", {"segmentation", "geometry", "ranking", "scene", "scene-object",
                            "object-object"});
  holiscene::CrfLearningConfig& l = *crf.mutable_learning();
  l.set_train_k(6);
  l.add_c_values(0.01);
  l.add_epsilon_values(1);
  l.set_validation_fraction(0.5);
  l.set_outer_iterations(8);
  l.set_tolerance(0);
  crf.mutable_inference()->add_k(6);
  crf.mutable_inference()->add_k(15);
  return e;
}

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Status WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  return out ? Status::OK() : Status::IOError(path + ": cannot write");
}

int Count(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + what.size())) ++n;
  return n;
}

// The HTML of the table whose data-id is `id` ("" when absent).
std::string TableHtml(const std::string& html, const std::string& id) {
  const size_t at = html.find("data-id=\"" + id + "\"");
  if (at == std::string::npos) return "";
  const size_t end = html.find("</table>", at);
  return html.substr(at, end == std::string::npos ? std::string::npos : end - at);
}

// Whether `table` has a cell of a class starting with `kind` ("num", "paper") holding `text`.
bool HasCell(const std::string& table, const std::string& kind, const std::string& text) {
  return std::regex_search(table, std::regex("<td class=\"" + kind + "[^\"]*\">" +
                                             std::regex_replace(text, std::regex(R"([.()])"), R"(\$&)") +
                                             "</td>"));
}

// The Markdown block of the table titled `title`, up to the next blank line after its rows.
std::string MarkdownTable(const std::string& md, const std::string& title) {
  const size_t at = md.find("### " + title);
  if (at == std::string::npos) return "";
  const size_t rows = md.find("\n|", at);
  if (rows == std::string::npos) return "";
  const size_t end = md.find("\n\n", rows + 1);
  return md.substr(at, end == std::string::npos ? std::string::npos : end - at);
}

// The paper's tables as transcribed: Table 2's cells in the report's order (P, R, F1) from the
// paper's recall / precision / F1, each F1 that of its P and R to the paper's rounding (0.03
// points); Table 3's m summing to its overall m (3050), cabinet its m_max, and its seg. column
// summing to 145.7 (the sum ../shared/REFERENCE.md quotes), to 0.05 points.
TEST(PaperFigures, TablesAsThePaperPrintsThem) {
  const report::PaperDetection all15 = report::PaperTable2("all", 15);
  ASSERT_TRUE(all15.precision && all15.recall && all15.f1);
  EXPECT_NEAR(*all15.precision, 0.3704, 1e-12);
  EXPECT_NEAR(*all15.recall, 0.3419, 1e-12);
  EXPECT_NEAR(*all15.f1, 0.3556, 1e-12);
  const report::PaperDetection dpm8 = report::PaperTable2(report::kPaperDpm, 8);
  ASSERT_TRUE(dpm8.precision && dpm8.recall);
  EXPECT_NEAR(*dpm8.precision, 0.0447, 1e-12);
  EXPECT_NEAR(*dpm8.recall, 0.3822, 1e-12);
  int cells = 0;
  std::vector<report::PaperDetection> rows;
  for (int k : report::PaperTable2Ks()) {
    rows.push_back(report::PaperTable2(report::kPaperDpm, k));
    for (std::string_view c : report::PaperConfigurations()) rows.push_back(report::PaperTable2(c, k));
  }
  for (std::string_view c : report::PaperConfigurations()) rows.push_back(report::PaperTable2Milp(c));
  for (const report::PaperDetection& p : rows) {
    ASSERT_TRUE(p.precision && p.recall && p.f1);
    EXPECT_NEAR(F1(*p.precision, *p.recall), *p.f1, 3e-4);
    ++cells;
  }
  EXPECT_EQ(cells, 4 * 6 + 5);
  EXPECT_FALSE(report::PaperTable2("all", 6).f1);
  EXPECT_FALSE(report::PaperTable2("baseline", 15).f1) << "not a configuration of the paper's";
  EXPECT_FALSE(report::PaperTable2Milp(report::kPaperDpm).f1);

  const std::vector<std::string> classes = {
      "mantel", "counter", "toilet", "sink", "bathtub", "bed", "headboard", "table", "shelf",
      "cabinet", "sofa", "chair", "chest", "refrigerator", "oven", "microwave", "blinds",
      "curtain", "board", "monitor", "printer"};
  int m_sum = 0, m_max = 0;
  double seg_sum = 0;
  for (const std::string& c : classes) {
    const report::PaperClassF1 p = report::PaperTable3(c, "seg.");
    ASSERT_TRUE(p.count && p.reweighted_f1) << c;
    m_sum += *p.count;
    m_max = std::max(m_max, *p.count);
    seg_sum += *p.reweighted_f1;
    for (std::string_view config : report::PaperConfigurations())
      EXPECT_TRUE(report::PaperTable3(c, config).reweighted_f1) << c << " " << config;
  }
  EXPECT_EQ(m_sum, report::kPaperTable3OverallCount);
  EXPECT_EQ(m_max, *report::PaperTable3("cabinet", "all").count);
  EXPECT_NEAR(*report::PaperTable3("cabinet", "all").reweighted_f1, 0.445, 1e-12);
  EXPECT_NEAR(seg_sum, 1.457, 5e-4);
  EXPECT_NEAR(*report::PaperTable3Overall("all"), 0.3504, 1e-12);
  EXPECT_NEAR(*report::PaperTable3Overall("seg."), 0.2822, 1e-12);
  EXPECT_FALSE(report::PaperTable3("cabinet", "baseline").reweighted_f1);
  EXPECT_FALSE(report::PaperTable3("lamp", "all").count);
}

class ReportTest : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing_util::TempDir;
    experiment_ = new holiscene::ExperimentConfig;
    variant_ = new holiscene::ExperimentConfig;
    setup_error_ = new std::string;
    const Status s = RunPipeline();
    if (!s.ok()) *setup_error_ = s.ToString();
  }
  static void TearDownTestSuite() {
    store_.reset();
    delete experiment_;
    delete variant_;
    delete setup_error_;
    delete dir_;
  }
  void SetUp() override {
    if (!setup_error_->empty()) FAIL() << "the tiny experiment did not run: " << *setup_error_;
  }

  static Status RunPipeline() {
    auto t0 = Clock::now();
    HS_RETURN_IF_ERROR(testing_util::WriteSmallDemoDataset(kRepo, dir_->Sub("synth"), kFrames,
                                                           kTrainFrames));
    *experiment_ = TinyExperiment(dir_->path());
    HS_ASSIGN_OR_RETURN(store_, ArtifactStore::Open(dir_->Sub("store")));
    const StageContext context = Context(*experiment_);
    HS_RETURN_IF_ERROR(RunDatasetStage(*store_, *experiment_, "/", context.runner).status());
    HS_RETURN_IF_ERROR(RunLayoutStage(context).status());
    HS_RETURN_IF_ERROR(RunGtCuboidsStage(context).status());
    HS_RETURN_IF_ERROR(RunBoundaryStages(context).status());
    HS_RETURN_IF_ERROR(RunProposalsStage(context).status());
    HS_RETURN_IF_ERROR(RunRankerStage(context).status());
    HS_RETURN_IF_ERROR(RunCandidatesStage(context).status());
    HS_RETURN_IF_ERROR(RunSuperpixelsStage(context).status());
    HS_RETURN_IF_ERROR(RunDescriptorStages(context).status());
    HS_RETURN_IF_ERROR(RunUnaryModelsStage(context).status());
    HS_RETURN_IF_ERROR(RunFeaturesStage(context).status());
    HS_RETURN_IF_ERROR(RunCrfTrainingStages(context).status());
    HS_RETURN_IF_ERROR(RunCrfScoresStages(context).status());
    std::printf("[timing] stages: %.1f s\n", SecondsSince(t0));
    t0 = Clock::now();
    for (const std::string& name : ApplicableEvaluations(context))
      HS_RETURN_IF_ERROR(EvaluateAndStore(context, name).status().WithContext("eval " + name));
    std::printf("[timing] evaluations: %.1f s\n", SecondsSince(t0));
    // The variant: another CRF C, so its CRF stages and evaluations are not in the store, while
    // everything upstream is shared.
    *variant_ = *experiment_;
    variant_->set_name("variant");
    variant_->mutable_crf()->mutable_learning()->set_c_values(0, 0.1);
    HS_RETURN_IF_ERROR(WriteExperimentFile(*experiment_, ExperimentFile()));
    HS_RETURN_IF_ERROR(WriteExperimentFile(*variant_, VariantFile()));
    return Status::OK();
  }

  static Status WriteExperimentFile(const holiscene::ExperimentConfig& e, const std::string& path) {
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    std::string text;  // not ToTextFormat: it shortens long strings (paths) for display
    if (!google::protobuf::TextFormat::PrintToString(e, &text))
      return Status::Internal(path + ": cannot print the experiment");
    return WriteText(path, text);
  }
  static std::string ExperimentFile() { return dir_->Sub("tiny/experiment.pbtxt"); }
  static std::string VariantFile() { return dir_->Sub("variant/experiment.pbtxt"); }

  static StageContext Context(const holiscene::ExperimentConfig& e) {
    return testing_util::ContextFor(*store_, e, 2);
  }

  static StatusOr<std::string> StoredJson(const std::string& evaluation) {
    HS_ASSIGN_OR_RETURN(StoredMetrics m, ReadStoredMetrics(Context(*experiment_), evaluation));
    return m.metrics.json();
  }

  static testing_util::TempDir* dir_;
  static holiscene::ExperimentConfig* experiment_;
  static holiscene::ExperimentConfig* variant_;
  static std::string* setup_error_;
  static std::unique_ptr<ArtifactStore> store_;
};
testing_util::TempDir* ReportTest::dir_ = nullptr;
holiscene::ExperimentConfig* ReportTest::experiment_ = nullptr;
holiscene::ExperimentConfig* ReportTest::variant_ = nullptr;
std::string* ReportTest::setup_error_ = nullptr;
std::unique_ptr<ArtifactStore> ReportTest::store_;

TEST_F(ReportTest, HtmlHoldsEveryTableAndPlotWithTheStoredFigures) {
  const StageContext context = Context(*experiment_);
  const auto t0 = Clock::now();
  auto document = report::BuildReport({{ExperimentFile(), &context, ""}});
  ASSERT_TRUE(document.ok()) << document.status().ToString();
  const std::string html = report::RenderHtml(*document);
  std::printf("[timing] report: %.1f s, %zu bytes of HTML\n", SecondsSince(t0), html.size());

  // Self-contained: the policy, no script, nothing fetched.
  EXPECT_NE(html.find("<meta http-equiv=\"Content-Security-Policy\" content=\"default-src "
                      "&apos;none&apos;; img-src data:; style-src &apos;unsafe-inline&apos;\">"),
            std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_EQ(html.find("<link"), std::string::npos);
  EXPECT_EQ(html.find("https://"), std::string::npos);
  EXPECT_EQ(Count(html, "http://"), Count(html, "xmlns=\"http://www.w3.org/2000/svg\""))
      << "the only http:// is the SVG namespace";

  // Every table, each with rows.
  for (const char* id : {"experiments-table", "layout-table", "gt-fit-table", "boundaries-table",
                         "proposals-table", "recall-table", "recall-figures", "unaries-table",
                         "unaries-per-class", "table1-table", "learning-table", "table2-table",
                         "table2-one-to-one", "table2-amodal", "table3-table", "table3-reweighted",
                         "ap-summary", "ap-per-class-25", "ap-per-class-50"}) {
    const std::string table = TableHtml(html, id);
    ASSERT_FALSE(table.empty()) << "no table " << id;
    EXPECT_GE(Count(table, "<tr>") + Count(table, "<tr class=\"group\">"), 3) << id;
    if (std::string(id) != "experiments-table") {
      EXPECT_GE(Count(table, "<td class=\"num"), 1) << id << " has no figure of ours";
    }
  }
  // Every plot: Fig. 4, confusion heat maps, learning curves, F1 bars, PR curves; and the gallery.
  for (const char* id : {"id=\"fig4\"", "id=\"unaries-confusion-0-seg_geo\"",
                         "id=\"unaries-confusion-0-scene\"", "id=\"table1-confusion-0-objects\"",
                         "id=\"table1-confusion-0-scenes\"", "id=\"learning-curves-0\"",
                         "id=\"learning-0-0\"", "id=\"table3-bars-0\"", "id=\"gallery-0-0\""})
    EXPECT_NE(html.find(id), std::string::npos) << id;
  // AP's precision-recall curves per class: drawn when the stored figures hold a point of one,
  // else said. (On the tiny experiment whether any candidate is labelled its true class is
  // chance.)
  {
    auto ap = StoredJson("ap");
    ASSERT_TRUE(ap.ok()) << ap.status().ToString();
    bool any_point = false;
    for (const auto& [config, by_iou] : nlohmann::json::parse(*ap).at("curves").items())
      for (const auto& [iou, by_class] : by_iou.items())
        for (const auto& [cls, curve] : by_class.items())
          any_point = any_point || !curve.at("recall").empty();
    EXPECT_EQ(html.find("id=\"pr-curves-0\"") != std::string::npos, any_point);
    EXPECT_EQ(html.find("no precision-recall curve to draw") != std::string::npos, !any_point);
  }
  EXPECT_GE(Count(html, "<polyline"), 10);  // curves
  EXPECT_GE(Count(html, "<img alt=\""), 2);
  EXPECT_GE(Count(html, "src=\"data:image/png;base64,iVBORw0KGgo"), 2);  // PNG signature
  // Everything here was stored: no "not evaluated" line, and every key is in the provenance.
  EXPECT_EQ(html.find("not evaluated"), std::string::npos);
  for (const std::string& name : ApplicableEvaluations(context)) {
    auto key = MetricsKey(context, name);
    ASSERT_TRUE(key.ok());
    EXPECT_NE(html.find("provenance: " + report::EscapeHtml(kExperimentName) + " · " + key->ToString()),
              std::string::npos) << name;
  }
  auto dataset = DatasetStageKey(*experiment_, "/");
  ASSERT_TRUE(dataset.ok());
  EXPECT_NE(html.find(dataset->ToString()), std::string::npos);

  // Our figures as stored, the paper's beside them.
  auto table1 = StoredJson("table1");
  ASSERT_TRUE(table1.ok()) << table1.status().ToString();
  const nlohmann::json t1 = nlohmann::json::parse(*table1);
  const std::string table1_html = TableHtml(html, "table1-table");
  int checked = 0;
  for (const auto& row : t1["configs"]) {
    if (!row["objects"].is_number()) continue;
    const std::string cell = fmt::format("{:.1f}", 100 * row["objects"].get<double>());
    EXPECT_TRUE(HasCell(table1_html, "num", cell)) << row["name"] << " " << cell;
    ++checked;
  }
  EXPECT_EQ(checked, 2);
  EXPECT_NE(table1_html.find("paper (NYUv2)"), std::string::npos);
  EXPECT_TRUE(HasCell(table1_html, "paper", "60.5"));  // all combined: objects
  EXPECT_TRUE(HasCell(table1_html, "paper", "58.7"));  // and scenes
  EXPECT_TRUE(HasCell(TableHtml(html, "unaries-table"), "paper", "54.5"));
  EXPECT_TRUE(HasCell(TableHtml(html, "recall-table"), "paper", "43.0"));
  EXPECT_TRUE(HasCell(TableHtml(html, "recall-table"), "paper", "75.0"));
  for (const char* id : {"table2-table", "table3-reweighted"}) {
    const std::string table = TableHtml(html, id);
    EXPECT_NE(table.find("paper (NYUv2)"), std::string::npos) << id;
  }
  // Table 2: the paper's figures as it prints them, beside ours at the Ks both have (here 15);
  // its DPM row is the paper's alone (ours "-"), its MILP row last.
  const std::string table2_html = TableHtml(html, "table2-table");
  EXPECT_TRUE(HasCell(table2_html, "paper", "35.56"));  // all, K = 15: F1
  EXPECT_TRUE(HasCell(table2_html, "paper", "37.04"));  // precision
  EXPECT_TRUE(HasCell(table2_html, "paper", "34.19"));  // recall
  EXPECT_FALSE(HasCell(table2_html, "paper", "35.23")) << "K = 8 is not one of ours here";
  EXPECT_TRUE(std::regex_search(
      table2_html,
      std::regex("<td class=\"text\">DPM \\(paper&apos;s context-free reference\\)</td>"
                 "(<td class=\"missing[^\"]*\">-</td>){3}<td class=\"paper[^\"]*\">3\\.56</td>"
                 "<td class=\"paper\">40\\.47</td><td class=\"paper\">6\\.54</td>")))
      << table2_html.substr(0, 3000);
  EXPECT_NE(table2_html.find("MILP"), std::string::npos);
  EXPECT_TRUE(HasCell(table2_html, "paper", "41.92"));  // MILP, all: precision
  // Table 3: the paper's reweighted F1 per configuration and its pooled overall row, beside our
  // pooled overall F1 as stored; the plain table has no paper column (the paper prints none).
  const std::string reweighted_html = TableHtml(html, "table3-reweighted");
  EXPECT_TRUE(HasCell(reweighted_html, "paper", "44.5"));   // cabinet, all
  EXPECT_TRUE(HasCell(reweighted_html, "paper", "27.8"));   // cabinet, seg.
  EXPECT_TRUE(HasCell(reweighted_html, "paper", "566"));    // cabinet's m
  EXPECT_TRUE(HasCell(reweighted_html, "paper", "35.04"));  // overall, all
  EXPECT_TRUE(HasCell(reweighted_html, "paper", "28.22"));  // overall, seg.
  EXPECT_TRUE(HasCell(reweighted_html, "paper", "3050"));
  EXPECT_EQ(TableHtml(html, "table3-table").find("paper (NYUv2)"), std::string::npos);
  auto per_class = StoredJson("per-class");
  ASSERT_TRUE(per_class.ok()) << per_class.status().ToString();
  const nlohmann::json pc = nlohmann::json::parse(*per_class);
  ASSERT_TRUE(pc["overall"]["f1"]["all"].is_number());
  const std::string overall_all =
      fmt::format("{:.1f}", 100 * pc["overall"]["f1"]["all"].get<double>());
  const size_t overall_row =
      reweighted_html.find("<td class=\"text\">overall (every class pooled)</td>");
  ASSERT_NE(overall_row, std::string::npos);
  EXPECT_TRUE(HasCell(reweighted_html.substr(overall_row), "num", overall_all)) << overall_all;
  // The pooled overall is not the mean of the classes' F1 (the mean row is separate).
  EXPECT_NE(reweighted_html.find("<td class=\"text\">mean (classes with m &gt; 0)</td>"),
            std::string::npos);
  // Table 2's precision-recall plots: one per K, curves of "all" and the baseline, the
  // configurations' operating points and the paper's "all" at K = 15.
  for (const char* id : {"id=\"table2-pr-0\"", "id=\"table2-pr-0-6\"", "id=\"table2-pr-0-15\""})
    EXPECT_NE(html.find(id), std::string::npos) << id;
  const size_t pr15 = html.find("id=\"table2-pr-0-15\"");
  ASSERT_NE(pr15, std::string::npos);
  const std::string pr15_svg = html.substr(pr15, html.find("</svg>", pr15) - pr15);
  EXPECT_GE(Count(pr15_svg, "<polyline"), 2) << "all and the baseline";
  EXPECT_NE(pr15_svg.find(">paper all (NYUv2)<"), std::string::npos);
  EXPECT_GE(Count(pr15_svg, "<circle"), 4) << "3 operating points and the paper's";
  // Ours are labelled with the experiment's dataset.
  EXPECT_NE(table1_html.find("<span class=\"sub\">synth (synthetic, NYUv2 layout)</span>"),
            std::string::npos);
  auto detect = StoredJson("detect");
  ASSERT_TRUE(detect.ok());
  const nlohmann::json d = nlohmann::json::parse(*detect);
  const double f1 = d["K"]["15"]["all"]["f1"].get<double>();
  EXPECT_TRUE(HasCell(TableHtml(html, "table2-table"), "num", fmt::format("{:.1f}", 100 * f1)));
}

TEST_F(ReportTest, NamesAreEscapedEverywhere) {
  const StageContext context = Context(*experiment_);
  report::ReportOptions options;
  options.gallery = false;
  auto document = report::BuildReport({{ExperimentFile(), &context, ""}}, options);
  ASSERT_TRUE(document.ok()) << document.status().ToString();
  const std::string html = report::RenderHtml(*document);
  EXPECT_EQ(html.find("<ctx>"), std::string::npos);
  EXPECT_EQ(html.find("<\"demo\">"), std::string::npos);
  EXPECT_NE(html.find("seg. &amp; geo. &lt;ctx&gt;"), std::string::npos);
  EXPECT_NE(html.find("tiny &lt;&quot;demo&quot;&gt; &amp; co"), std::string::npos);
  // In the learning curves' SVG titles too (XML escaping).
  EXPECT_NE(html.find("<title>seg. &amp; geo. &lt;ctx&gt;</title>"), std::string::npos);
  const std::string md = report::RenderMarkdown(*document);
  EXPECT_EQ(md.find("<ctx>"), std::string::npos);
  EXPECT_NE(md.find("seg. &amp; geo. &lt;ctx&gt;"), std::string::npos);
}

TEST_F(ReportTest, MarkdownHasTheSameTablesAndItsFiguresAreWritten) {
  const StageContext context = Context(*experiment_);
  auto document = report::BuildReport({{ExperimentFile(), &context, ""}});
  ASSERT_TRUE(document.ok()) << document.status().ToString();
  const std::string dir = dir_->Sub("written");
  ASSERT_TRUE(report::WriteReport(*document, dir).ok());
  const std::string html = Slurp(dir + "/report.html");
  const std::string md = Slurp(dir + "/report.md");
  ASSERT_FALSE(html.empty());
  ASSERT_FALSE(md.empty());
  // As many tables, and each titled table with as many rows.
  EXPECT_EQ(Count(html, "<table"), Count(md, "\n| --- |"));
  for (const std::string id :
       {"table1-table", "table2-table", "table3-table", "table3-reweighted", "ap-summary"}) {
    const report::Table* table = nullptr;
    for (const report::Section& s : document->sections)
      for (const report::Block& b : s.blocks)
        if (const auto* t = std::get_if<report::Table>(&b); t && t->id == id) table = t;
    ASSERT_NE(table, nullptr) << id;
    const std::string block = MarkdownTable(md, table->title);
    ASSERT_FALSE(block.empty()) << table->title;
    // Header, separator, then the rows.
    EXPECT_EQ(Count(block, "\n|"), static_cast<int>(table->rows.size()) + 2) << id;
    if (id == "ap-summary" || id == "table3-table") {
      EXPECT_EQ(block.find("paper (NYUv2)"), std::string::npos)
          << id << ": the paper reports no AP, and no plain per-class F1";
    } else {
      EXPECT_NE(block.find("paper (NYUv2)"), std::string::npos) << id;
    }
  }
  const std::string t1 = MarkdownTable(md, "Table 1. Label accuracy on ground-truth cuboids (%)");
  EXPECT_NE(t1.find("| configuration | tiny &lt;\"demo\"&gt; &amp; co: objects | tiny &lt;\"demo\"&gt; "
                    "&amp; co: scenes | paper (NYUv2): objects | paper (NYUv2): scenes |"),
            std::string::npos)
      << t1.substr(0, 400);
  EXPECT_NE(md.find("Columns: tiny &lt;\"demo\"&gt; &amp; co: synth (synthetic, NYUv2 layout)."),
            std::string::npos);
  EXPECT_NE(t1.find("| all combined |"), std::string::npos);
  EXPECT_NE(t1.find("*60.5*"), std::string::npos);
  // Every figure referenced is a file beside it: SVG documents and PNGs.
  const std::regex ref(R"(\]\((figures/[^)]+)\))");
  int figures = 0;
  for (auto it = std::sregex_iterator(md.begin(), md.end(), ref); it != std::sregex_iterator(); ++it) {
    const std::string path = dir + "/" + (*it)[1].str();
    const std::string bytes = Slurp(path);
    ASSERT_FALSE(bytes.empty()) << path;
    if (path.size() > 4 && path.substr(path.size() - 4) == ".svg")
      EXPECT_EQ(bytes.rfind("<?xml", 0), 0u) << path;
    else
      EXPECT_EQ(bytes.substr(1, 3), "PNG") << path;
    ++figures;
  }
  EXPECT_GE(figures, 10);
  EXPECT_NE(md.find("](figures/fig4.svg)"), std::string::npos);
}

TEST_F(ReportTest, ExperimentsSideBySideAndWhatIsNotEvaluatedIsSaid) {
  const StageContext a = Context(*experiment_);
  const StageContext b = Context(*variant_);
  report::ReportOptions options;
  options.gallery = false;
  auto document = report::BuildReport({{ExperimentFile(), &a, ""}, {VariantFile(), &b, ""}}, options);
  ASSERT_TRUE(document.ok()) << document.status().ToString();
  const std::string html = report::RenderHtml(*document);
  // The shared evaluations: one column group each.
  const std::string unaries = TableHtml(html, "unaries-table");
  EXPECT_NE(unaries.find(">tiny &lt;&quot;demo&quot;&gt; &amp; co<span"), std::string::npos);
  EXPECT_NE(unaries.find(">variant<span"), std::string::npos);
  // The variant's CRF evaluations are not stored: a line each, with the command.
  for (const char* evaluation : {"table1", "learning", "detect", "per-class", "ap"}) {
    EXPECT_NE(html.find("variant: " + std::string(evaluation) + ": not evaluated: run <code>hs-eval " +
                        evaluation + " --experiment " + VariantFile() + "</code>"),
              std::string::npos)
        << evaluation;
  }
  // Its Table 1 has only the first experiment's columns.
  EXPECT_EQ(TableHtml(html, "table1-table").find(">variant<"), std::string::npos);
  const std::string md = report::RenderMarkdown(*document);
  EXPECT_NE(md.find("> variant: table1: not evaluated: run `hs-eval table1 --experiment " + VariantFile() + "`"),
            std::string::npos);
}

TEST_F(ReportTest, ExecutableWritesThePageAndFailsInOneLine) {
  const std::string out = HS_REPORT_OUTPUT_DIR;
  std::filesystem::remove_all(out);
  const auto t0 = Clock::now();
  auto r = testing_util::RunProcess({HS_REPORT_BIN, "--experiment", ExperimentFile(), "--experiment",
                                     VariantFile(), "--cache", dir_->Sub("store"), "--out", out, "-q"});
  std::printf("[timing] hs-report: %.1f s\n", SecondsSince(t0));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string html = Slurp(out + "/report.html");
  ASSERT_FALSE(html.empty());
  EXPECT_LT(html.size(), 10u << 20) << "the page stays under 10 MB";
  EXPECT_NE(html.find("id=\"gallery-0-0\""), std::string::npos);
  EXPECT_NE(html.find("variant: table1: not evaluated"), std::string::npos);
  EXPECT_FALSE(Slurp(out + "/report.md").empty());
  // A missing experiment file, a missing store: one line, non-zero exit, nothing written.
  auto missing = testing_util::RunProcess({HS_REPORT_BIN, "--experiment", dir_->Sub("nope.pbtxt"),
                                           "--cache", dir_->Sub("store"), "--out", dir_->Sub("x")});
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_EQ(Count(missing.err, "\n"), 1) << missing.err;
  EXPECT_EQ(missing.err.rfind("hs-report: error: ", 0), 0u) << missing.err;
  EXPECT_NE(missing.err.find("nope.pbtxt"), std::string::npos) << missing.err;
  auto no_store = testing_util::RunProcess({HS_REPORT_BIN, "--experiment", ExperimentFile(), "--cache",
                                            dir_->Sub("no-store"), "--out", dir_->Sub("y")});
  EXPECT_NE(no_store.exit_code, 0);
  EXPECT_EQ(Count(no_store.err, "\n"), 1) << no_store.err;
  EXPECT_EQ(no_store.err.rfind("hs-report: error: ", 0), 0u) << no_store.err;
  EXPECT_FALSE(std::filesystem::exists(dir_->Sub("x")));
  EXPECT_FALSE(std::filesystem::exists(dir_->Sub("y")));
}

}  // namespace
}  // namespace hs
