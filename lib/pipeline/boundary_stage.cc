#include "lib/pipeline/boundary_stage.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>

#include "lib/core/rng.h"
#include "lib/eval/boundary_benchmark.h"
#include "lib/io/png.h"
#include "lib/learn/logistic_regression.h"
#include "lib/pipeline/dataset_stage.h"
#include "lib/pipeline/frame_data.h"
#include "lib/pipeline/model_from.h"

namespace hs {
namespace {

const holiscene::BoundaryConfig& ConfigOf(const StageContext& context) {
  return context.experiment->boundaries();
}

StatusOr<StageKey> DatasetKey(const StageContext& context) {
  return DatasetStageKey(*context.experiment, context.experiment_dir);
}

// A full-size boundary mask (nonzero = boundary) on the working grid: a working pixel is a
// boundary when any full-size pixel of its block is.
cv::Mat ShrinkMask(const cv::Mat& mask, int factor, int w, int h) {
  cv::Mat out(h, w, CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < h * factor && y < mask.rows; ++y)
    for (int x = 0; x < w * factor && x < mask.cols; ++x)
      if (mask.at<uint8_t>(y, x)) out.at<uint8_t>(y / factor, x / factor) = 255;
  return out;
}

StatusOr<std::string> EncodeProbability(const cv::Mat& p, const std::string& what) {
  cv::Mat q;
  p.convertTo(q, CV_16UC1, 65535.0);
  return EncodePng(q, what);
}

StatusOr<cv::Mat> DecodeProbability(const std::string& bytes, const std::string& what) {
  HS_ASSIGN_OR_RETURN(cv::Mat q, DecodePng(bytes, PixelKind::kGray16, what));
  cv::Mat p;
  q.convertTo(p, CV_32FC1, 1.0 / 65535.0);
  return p;
}

void WeightsToProto(const std::vector<std::string>& names, const std::vector<double>& weights,
                    double bias, holiscene::BoundaryCueWeights* out) {
  out->clear_cues();
  for (const std::string& name : names) out->add_cues(name);
  out->clear_weights();
  for (double w : weights) out->add_weights(w);
  out->set_bias(bias);
}

StatusOr<std::vector<std::string>> TrainingFrames(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageKey dataset, DatasetKey(context));
  HS_RETURN_IF_ERROR(RequireComplete(*context.store, dataset));
  holiscene::Split split;
  HS_RETURN_IF_ERROR(context.store->Get(dataset.ItemKey("@split"), &split));
  const int n = split.train_size();
  const int k = std::min(n, ConfigOf(context).train_frames());
  std::vector<std::string> frames;
  for (int i = 0; i < k; ++i) frames.push_back(split.train(static_cast<int>(
      static_cast<int64_t>(i) * n / k)));
  return frames;
}

struct ModalityCues {
  BoundaryCues rgb, depth;
  cv::Mat orientation;
};

// The cues of a frame, in memory this thread keeps for its next frame (see GpbWorkspace): the
// result is valid until the thread's next call.
StatusOr<const ModalityCues*> CuesOf(const BoundaryFrame& f, const GpbOptions& options) {
  struct Scratch {
    std::unique_ptr<GpbWorkspace, void (*)(GpbWorkspace*)> workspace = NewGpbWorkspace();
    ModalityCues cues;
  };
  thread_local Scratch scratch;
  ModalityCues& m = scratch.cues;
  HS_RETURN_IF_ERROR(ComputeRgbCues(f.rgb, options, *scratch.workspace, &m.rgb));
  HS_RETURN_IF_ERROR(ComputeDepthCues(f.depth, f.camera, options, *scratch.workspace, &m.depth));
  m.orientation = DominantOrientation({&m.rgb, &m.depth});
  return &m;
}

}  // namespace

GpbOptions GpbOptionsFrom(const holiscene::BoundaryConfig& config, uint64_t seed) {
  GpbOptions o;
  o.num_eigenvectors = config.num_eigenvectors();
  o.spectral_downsample = config.spectral_downsample();
  o.seed = seed;
  return o;
}

cv::Mat ShrinkDepth(const DepthImage& depth, int factor) {
  const int w = depth.width / factor, h = depth.height / factor;
  cv::Mat out(h, w, CV_32FC1, cv::Scalar(0));
  const int need = (factor * factor + 1) / 2;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double sum = 0;
      int valid = 0;
      for (int dy = 0; dy < factor; ++dy)
        for (int dx = 0; dx < factor; ++dx) {
          const float z = depth.At(x * factor + dx, y * factor + dy);
          if (IsValidDepth(z)) sum += z, ++valid;
        }
      if (valid >= need) out.at<float>(y, x) = static_cast<float>(sum / valid);
    }
  return out;
}

StatusOr<BoundaryFrame> PrepareBoundaryFrame(const holiscene::Frame& frame,
                                             const holiscene::BoundaryConfig& config) {
  const int factor = config.downsample();
  BoundaryFrame f;
  HS_ASSIGN_OR_RETURN(cv::Mat rgb, RgbOf(frame));
  HS_ASSIGN_OR_RETURN(DepthImage filled, DepthOf(frame));
  HS_ASSIGN_OR_RETURN(std::optional<DepthImage> raw, RawDepthOf(frame));
  const int w = rgb.cols / factor, h = rgb.rows / factor;
  if (w < 16 || h < 16)
    return Status::InvalidArgument(fmt::format(
        "frame {}: {}x{} shrunk by boundaries.downsample {} is too small", frame.id(), rgb.cols,
        rgb.rows, factor));
  cv::resize(rgb(cv::Rect(0, 0, w * factor, h * factor)), f.rgb, cv::Size(w, h), 0, 0,
             cv::INTER_AREA);
  f.depth = ShrinkDepth(raw ? *raw : filled, factor);
  const Intrinsics k = IntrinsicsOf(frame);
  f.camera = {k.fx / factor, k.fy / factor, (k.cx + 0.5) / factor - 0.5,
              (k.cy + 0.5) / factor - 0.5};

  HS_ASSIGN_OR_RETURN(cv::Mat labels, LabelsOf(frame));
  if (labels.empty()) return f;
  HS_ASSIGN_OR_RETURN(cv::Mat instances, InstancesOf(frame));
  cv::Mat objects(labels.rows, labels.cols, CV_32SC1);
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x)
      objects.at<int>(y, x) = labels.at<uint16_t>(y, x) * 65536 +
                              (instances.empty() ? 0 : instances.at<uint16_t>(y, x));
  HS_ASSIGN_OR_RETURN(cv::Mat truth, BoundariesOfLabels(objects, /*ignore_label=*/0));
  f.truth_complete = !instances.empty();
  if (f.truth_complete) {
    cv::Mat z(filled.height, filled.width, CV_32FC1, filled.depth.data());
    HS_ASSIGN_OR_RETURN(cv::Mat steps, DepthDiscontinuities(z.clone(), config.depth_jump()));
    cv::bitwise_or(truth, steps, truth);
  }
  f.truth = ShrinkMask(truth, factor, w, h);
  f.labelled = ShrinkMask(labels != 0, factor, w, h);
  return f;
}

StatusOr<DecodedBoundaryMaps> DecodeBoundaryMaps(const holiscene::BoundaryMaps& maps,
                                                 const std::string& item) {
  DecodedBoundaryMaps d;
  HS_ASSIGN_OR_RETURN(d.rgb, DecodeProbability(maps.rgb_png(), "boundaries " + item + " rgb"));
  HS_ASSIGN_OR_RETURN(d.depth,
                      DecodeProbability(maps.depth_png(), "boundaries " + item + " depth"));
  HS_ASSIGN_OR_RETURN(d.rgbd, DecodeProbability(maps.rgbd_png(), "boundaries " + item + " rgbd"));
  HS_ASSIGN_OR_RETURN(cv::Mat o, DecodePng(maps.orientation_png(), PixelKind::kLabel16,
                                           "boundaries " + item + " orientation"));
  o.convertTo(d.orientation, CV_8UC1);
  return d;
}

namespace {

// The three stages' definitions, the one source of their keys.
StatusOr<StageDefinition> SamplesDefinition(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageKey dataset, DatasetKey(context));
  // The seed draws the textons' k-means.
  return StageDefinition{"boundary-samples", kBoundaryCodeVersion, &ConfigOf(context),
                         {dataset, SeedKey(context.experiment->seed())}};
}
StatusOr<StageDefinition> ModelDefinition(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition samples, SamplesDefinition(context));
  return StageDefinition{"boundary-model", kBoundaryCodeVersion, &ConfigOf(context),
                         {KeyOf(samples)}};
}
// The boundary-model stage this experiment's maps read: its own, or with model_from the one of
// the experiment it names.
StatusOr<StageKey> ModelKey(const StageContext& context) {
  const holiscene::BoundaryConfig& config = ConfigOf(context);
  if (!config.has_model_from()) {
    HS_ASSIGN_OR_RETURN(StageDefinition def, ModelDefinition(context));
    return KeyOf(def);
  }
  HS_ASSIGN_OR_RETURN(std::unique_ptr<OtherExperiment> other,
                      LoadLender(context, "boundaries.model_from", config.model_from(),
                                 "cue weights", [](const holiscene::ExperimentConfig& x) {
                                   return x.boundaries().has_model_from();
                                 }));
  HS_ASSIGN_OR_RETURN(StageDefinition def, ModelDefinition(other->context));
  return KeyOf(def);
}
StatusOr<StageDefinition> MapsDefinition(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageKey dataset, DatasetKey(context));
  HS_ASSIGN_OR_RETURN(StageKey model, ModelKey(context));
  return StageDefinition{"boundaries", kBoundaryCodeVersion, &ConfigOf(context),
                         {dataset, model, SeedKey(context.experiment->seed())}};
}

// The stored cue weights must name the cues these settings compute, in order.
Status CheckCueNames(const holiscene::BoundaryCueWeights& stored,
                     const std::vector<std::string>& names, const std::string& what) {
  const bool same = stored.cues_size() == static_cast<int>(names.size()) &&
                    stored.weights_size() == stored.cues_size() &&
                    std::equal(names.begin(), names.end(), stored.cues().begin());
  if (same) return Status::OK();
  return Status::InvalidArgument(fmt::format(
      "boundaries.model_from: the {} weights are for {} cues ({}), these settings compute {} "
      "({}): the two experiments' boundaries settings differ", what, stored.cues_size(),
      fmt::join(stored.cues(), ", "), names.size(), fmt::join(names, ", ")));
}

}  // namespace

StatusOr<StageKey> BoundarySamplesStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition def, SamplesDefinition(context));
  return KeyOf(def);
}

StatusOr<StageKey> BoundaryModelStageKey(const StageContext& context) {
  return ModelKey(context);
}

StatusOr<StageKey> BoundariesStageKey(const StageContext& context) {
  HS_ASSIGN_OR_RETURN(StageDefinition def, MapsDefinition(context));
  return KeyOf(def);
}

// Stages boundary-samples and boundary-model: the cue weights learned on the training frames.
Status LearnBoundaryModel(const StageContext& context, const GpbOptions& options,
                          const StageKey& dataset) {
  ArtifactStore& store = *context.store;
  const holiscene::BoundaryConfig& config = ConfigOf(context);
  const uint64_t seed = context.experiment->seed();
  HS_ASSIGN_OR_RETURN(const StageKey model_key, ModelKey(context));
  HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> model_hit, CacheHit(store, model_key));
  if (model_hit) return Status::OK();
  // 1. Samples.
  HS_ASSIGN_OR_RETURN(std::vector<std::string> train, TrainingFrames(context));
  HS_ASSIGN_OR_RETURN(const StageDefinition samples_def, SamplesDefinition(context));
  HS_ASSIGN_OR_RETURN(StageRunSummary samples_run, RunPerFrameStage(
      store, samples_def, train,
      [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        holiscene::Frame frame;
        HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey(item), &frame));
        HS_ASSIGN_OR_RETURN(BoundaryFrame f, PrepareBoundaryFrame(frame, config));
        auto out = std::make_unique<holiscene::BoundarySamples>();
        if (f.truth.empty() || !f.truth_complete)
          return std::unique_ptr<google::protobuf::Message>(std::move(out));
        HS_ASSIGN_OR_RETURN(const ModalityCues* cues, CuesOf(f, options));
        const ModalityCues& m = *cues;
        // Boundary pixels, and pixels more than 2 working pixels from any boundary.
        cv::Mat distance;
        cv::Mat not_truth = f.truth == 0;
        cv::distanceTransform(not_truth, distance, cv::DIST_L2, 3);
        std::vector<cv::Point> positives, negatives;
        for (int y = 0; y < f.truth.rows; ++y)
          for (int x = 0; x < f.truth.cols; ++x) {
            if (f.truth.at<uint8_t>(y, x)) positives.emplace_back(x, y);
            else if (distance.at<float>(y, x) > 2.0f) negatives.emplace_back(x, y);
          }
        Rng rng = FrameRng(seed, "boundary-samples", item);
        out->set_num_rgb_cues(static_cast<int>(m.rgb.names.size()));
        out->set_num_depth_cues(static_cast<int>(m.depth.names.size()));
        std::vector<float> values;
        for (const auto* set : {&positives, &negatives}) {
          if (set->empty()) continue;
          for (int i = 0; i < config.samples_per_frame(); ++i) {
            const cv::Point p = (*set)[rng.UniformInt(set->size())];
            CueVector(m.rgb, m.orientation, p.x, p.y, &values);
            for (float v : values) out->add_rgb_cues(v);
            CueVector(m.depth, m.orientation, p.x, p.y, &values);
            for (float v : values) out->add_depth_cues(v);
            out->add_labels(set == &positives ? 1 : 0);
          }
        }
        return std::unique_ptr<google::protobuf::Message>(std::move(out));
      },
      context.runner));
  (void)samples_run;
  HS_RETURN_IF_ERROR(
      RequireWholeStore(context.runner, "boundary-model", "hs-extract boundaries --learn-only"));

  // 2. The model, from every sample (in the order of the training frames).
  const StageKey samples_key = KeyOf(samples_def);
  holiscene::BoundaryModel model;
  {
    std::vector<float> rgb, depth;
    std::vector<int> labels;
    int rgb_cues = 0, depth_cues = 0;
    for (const std::string& item : train) {
      holiscene::BoundarySamples s;
      HS_RETURN_IF_ERROR(store.Get(samples_key.ItemKey(item), &s));
      if (s.labels_size() == 0) continue;
      rgb_cues = s.num_rgb_cues();
      depth_cues = s.num_depth_cues();
      model.add_train_frames(item);
      rgb.insert(rgb.end(), s.rgb_cues().begin(), s.rgb_cues().end());
      depth.insert(depth.end(), s.depth_cues().begin(), s.depth_cues().end());
      labels.insert(labels.end(), s.labels().begin(), s.labels().end());
    }
    const std::vector<std::string> rgb_names = RgbCueNames(options);
    const std::vector<std::string> depth_names = DepthCueNames(options);
    for (auto [names, out, values, width] :
         {std::tuple{&rgb_names, model.mutable_rgb(), &rgb, rgb_cues},
          std::tuple{&depth_names, model.mutable_depth(), &depth, depth_cues}}) {
      std::vector<double> weights;
      double bias = 0;
      DefaultCueWeights(static_cast<int>(names->size()), &weights, &bias);
      WeightsToProto(*names, weights, bias, out);
      out->set_learned(false);
      if (labels.empty() || width != static_cast<int>(names->size())) continue;
      const Eigen::Index n = static_cast<Eigen::Index>(labels.size());
      Eigen::MatrixXd x(n, width);
      for (Eigen::Index i = 0; i < n; ++i)
        for (int c = 0; c < width; ++c) x(i, c) = (*values)[static_cast<size_t>(i) * width + c];
      LogisticRegressionOptions lr;
      lr.l2 = config.l2();
      LogisticFitSummary summary;
      auto fitted = FitLogisticRegression(x, labels, lr, &summary);
      if (!fitted.ok()) {
        spdlog::warn("boundary-model: {}; keeping the built-in weights", fitted.status().ToString());
        continue;
      }
      WeightsToProto(*names, fitted->weights, fitted->bias, out);
      out->set_learned(true);
      out->set_samples(static_cast<int>(n));
      out->set_mean_log_loss(summary.mean_log_loss);
    }
  }
  HS_ASSIGN_OR_RETURN(const StageDefinition model_def, ModelDefinition(context));
  return RunPerFrameStage(store, model_def, {}, nullptr, context.runner, {{"@model", &model}})
      .status();
}

StatusOr<StageRunSummary> RunBoundaryStages(const StageContext& context) {
  ArtifactStore& store = *context.store;
  const holiscene::BoundaryConfig& config = ConfigOf(context);
  const uint64_t seed = context.experiment->seed();
  const GpbOptions options = GpbOptionsFrom(config, seed);
  HS_RETURN_IF_ERROR(options.Check().WithContext("boundaries"));
  // The maps complete means the samples and the model were: nothing to read.
  HS_ASSIGN_OR_RETURN(const StageKey maps_key, BoundariesStageKey(context));
  HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> hit, CacheHit(store, maps_key));
  if (hit) return *hit;
  HS_ASSIGN_OR_RETURN(StageKey dataset, DatasetKey(context));
  HS_RETURN_IF_ERROR(RequireComplete(store, dataset));

  HS_ASSIGN_OR_RETURN(const StageKey model_key, ModelKey(context));
  holiscene::BoundaryModel stored;
  if (config.has_model_from()) {
    HS_ASSIGN_OR_RETURN(std::optional<StageRunSummary> lent, CacheHit(store, model_key));
    if (!lent)
      return Status::FailedPrecondition(fmt::format(
          "boundaries.model_from: the boundary model of {} ({}) is not in the store: run that "
          "experiment's boundaries (hs-extract boundaries) into it first",
          config.model_from(), model_key.ToString()));
    HS_RETURN_IF_ERROR(store.Get(model_key.ItemKey("@model"), &stored));
    HS_RETURN_IF_ERROR(CheckCueNames(stored.rgb(), RgbCueNames(options), "rgb"));
    HS_RETURN_IF_ERROR(CheckCueNames(stored.depth(), DepthCueNames(options), "depth"));
  } else {
    HS_RETURN_IF_ERROR(LearnBoundaryModel(context, options, dataset));
    HS_RETURN_IF_ERROR(store.Get(model_key.ItemKey("@model"), &stored));
  }
  if (context.learn_only) return LearnedModelSummary(store, model_key);
  auto weights_of = [](const holiscene::BoundaryCueWeights& w) {
    return std::vector<double>(w.weights().begin(), w.weights().end());
  };
  const std::vector<double> rgb_weights = weights_of(stored.rgb());
  const std::vector<double> depth_weights = weights_of(stored.depth());

  // 3. The maps.
  HS_ASSIGN_OR_RETURN(std::vector<std::string> items, ListStageItems(store, dataset));
  HS_ASSIGN_OR_RETURN(const StageDefinition maps_def, MapsDefinition(context));
  const double w = config.rgb_weight();
  return RunPerFrameStage(
      store, maps_def, items,
      [&](const std::string& item) -> StatusOr<std::unique_ptr<google::protobuf::Message>> {
        holiscene::Frame frame;
        HS_RETURN_IF_ERROR(store.Get(dataset.ItemKey(item), &frame));
        HS_ASSIGN_OR_RETURN(BoundaryFrame f, PrepareBoundaryFrame(frame, config));
        HS_ASSIGN_OR_RETURN(const ModalityCues* cues, CuesOf(f, options));
        const ModalityCues& m = *cues;
        HS_ASSIGN_OR_RETURN(cv::Mat rgb,
                            CombineCues(m.rgb, m.orientation, rgb_weights, stored.rgb().bias()));
        HS_ASSIGN_OR_RETURN(cv::Mat depth, CombineCues(m.depth, m.orientation, depth_weights,
                                                       stored.depth().bias()));
        cv::Mat rgbd = w * rgb + (1 - w) * depth;
        auto out = std::make_unique<holiscene::BoundaryMaps>();
        out->set_width(f.rgb.cols);
        out->set_height(f.rgb.rows);
        out->set_num_orientations(options.num_orientations);
        HS_ASSIGN_OR_RETURN(*out->mutable_rgb_png(), EncodeProbability(rgb, item + " gPb_rgb"));
        HS_ASSIGN_OR_RETURN(*out->mutable_depth_png(),
                            EncodeProbability(depth, item + " gPb_depth"));
        HS_ASSIGN_OR_RETURN(*out->mutable_rgbd_png(), EncodeProbability(rgbd, item + " gPb_rgbd"));
        HS_ASSIGN_OR_RETURN(*out->mutable_orientation_png(),
                            EncodePng(m.orientation, item + " orientation"));
        return std::unique_ptr<google::protobuf::Message>(std::move(out));
      },
      context.runner);
}

}  // namespace hs
