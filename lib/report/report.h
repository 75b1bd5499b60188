// hs-report: one document of the stored metrics of one or more experiments (document.h),
// written as a self-contained HTML page and a Markdown file with its figures beside it.
//
// The report reads and never computes: every figure comes from a stored evaluation
// (lib/pipeline/metrics_stage.h ReadStoredMetrics); an evaluation that is not stored is a
// visible "not evaluated: run `hs-eval NAME --experiment FILE`" line, not a failure. Contents,
// in order: the experiments and their provenance; layout, gt-fit, boundaries and proposals as
// plain tables; Fig. 4 (base recall against K); the unaries' accuracies and confusion matrices;
// Table 1 and its confusion matrices; the CRF learning curves; Table 2 (precision, recall, F1 at
// each K, with the release's precision-recall curves per K and each configuration's operating
// point); Table 3 (per-class F1 and reweighted F1, the pooled overall F1, with bars); average
// precision at 3D IoU 0.25 and 0.5 with per-class precision-recall curves; a gallery of the best
// and worst test frames by F1. Several experiments are laid side by side: one column group per
// experiment in every table. Published figures of the paper sit in a column group labelled
// "paper (NYUv2)".
// Thread-safety: BuildReport reads the stores in its own transactions; WriteReport writes files.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "lib/core/status.h"
#include "lib/pipeline/stage_context.h"
#include "lib/report/document.h"

namespace hs::report {

struct ExperimentInput {
  std::string file;                      // the experiment file as the user gave it
  const StageContext* context = nullptr;  // its store and config; borrowed
  std::string cache_flag;                // the --cache the user gave ("" = default), for commands
};

struct ReportOptions {
  std::string title = "holiscene report";
  // Gallery: this many best and this many worst test frames by F1, per experiment.
  int gallery_frames = 4;
  // Gallery pictures are shrunk to at most this width, pixels.
  int gallery_max_width_px = 960;
  // The gallery's PNGs together stay under this many bytes (pictures shrink further to fit),
  // so the page stays under about 10 MB.
  size_t gallery_budget_bytes = size_t{6} << 20;
  // Draw the gallery (off: the section says so; for tests of the tables alone).
  bool gallery = true;
};

// The document of `experiments`, in the order given. Errors: a store that cannot be read, a
// stored evaluation that fails its checks or whose JSON does not parse (naming its key).
// Missing evaluations are notes in the document.
StatusOr<Document> BuildReport(const std::vector<ExperimentInput>& experiments,
                               const ReportOptions& options = {});

// Writes DIR/report.html (self-contained: inline SVG, PNGs as data: URIs, a Content Security
// Policy that allows nothing from elsewhere, no script), DIR/report.md (the same tables, the
// figures referenced as files) and DIR/figures/ID.svg / ID.png. Creates DIR.
Status WriteReport(const Document& document, const std::string& dir);

}  // namespace hs::report
