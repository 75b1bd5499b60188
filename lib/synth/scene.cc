// Procedural rooms for the synthetic NYU-like generator: name tables, config validation,
// scene-type choice, furniture builders and their placement rules.
// Thread-safety: pure functions over their arguments; the name tables are immutable statics.
#include "lib/synth/scene.h"

#include "lib/core/proto_text.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <numbers>
#include <optional>
#include <set>
#include <utility>

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>

#include "lib/core/rng.h"
#include "schemas/options.pb.h"

namespace hs {
namespace {

namespace pb = google::protobuf;
using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::Vector3f;
using holiscene::SynthConfig;
using holiscene::SynthSceneType;

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;

// ---------------------------------------------------------------------------------------------
// Names.

struct LabelTable {
  std::vector<std::string> names;
  std::vector<int> class_of;  // per label index (0-based), -1 = not a class
  std::map<std::string, int, std::less<>> label_of;  // 1-based
};

const LabelTable& Labels() {
  static const LabelTable* table = [] {
    auto* t = new LabelTable;
    auto add = [t](const char* name, int class_index) {
      t->names.emplace_back(name);
      t->class_of.push_back(class_index);
      t->label_of[name] = static_cast<int>(t->names.size());
    };
    for (const char* n : {"floor", "wall", "ceiling", "door", "window"}) add(n, -1);
    // Raw names per class, as NYUv2 spells them ("refridgerator" is NYU's spelling).
    const std::vector<std::vector<const char*>> raw = {
        {"mantel"},        {"counter"},      {"toilet"},
        {"sink"},          {"bathtub"},      {"bed"},
        {"headboard"},     {"table", "desk", "coffee table"},
        {"shelves", "bookshelf"},            {"cabinet"},
        {"sofa"},          {"chair"},        {"night stand", "dresser", "chest"},
        {"refridgerator"}, {"oven", "stove"}, {"microwave"},
        {"blinds"},        {"curtain"},      {"whiteboard", "blackboard", "board"},
        {"monitor"},       {"printer"}};
    for (size_t c = 0; c < raw.size(); ++c)
      for (const char* n : raw[c]) add(n, static_cast<int>(c));
    for (const char* n :
         {"box", "pillow", "lamp", "books", "bottle", "cup", "bowl", "paper", "bag", "basket",
          "garbage bin", "plant", "picture", "clock", "towel", "keyboard", "television", "stool",
          "ottoman", "floor mat", "rug", "faucet", "laptop", "vase", "clothes", "mirror",
          "toilet paper", "computer", "shower curtain", "speaker", "telephone"})
      add(n, -1);
    return t;
  }();
  return *table;
}

// ---------------------------------------------------------------------------------------------
// Config validation.

std::string FormatNumber(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// The schema's (min_value)/(max_value), as loading a config file checks them.
Status CheckBounds(const pb::Message& m, const std::string& /*path*/) {
  return CheckFieldRanges(m, "synth config");
}

Status CheckPair(double lo, double hi, const char* lo_name, const char* hi_name) {
  if (lo > hi)
    return Status::InvalidArgument(std::string("synth config: ") + lo_name + " (" +
                                   FormatNumber(lo) + ") is above " + hi_name + " (" +
                                   FormatNumber(hi) + ")");
  return Status::OK();
}

// ---------------------------------------------------------------------------------------------
// Small maths.

double Clamp(double v, double lo, double hi) { return std::min(hi, std::max(lo, v)); }

// Mean times (1 + rel * N(0,1)), the normal cut at 2.5 sigma so sizes stay physical.
double Vary(Rng& r, double mean, double rel) {
  return mean * (1.0 + rel * Clamp(r.Normal(), -2.5, 2.5));
}

int Poisson(Rng& r, double lambda) {
  if (lambda <= 0) return 0;
  const double limit = std::exp(-lambda);
  int k = 0;
  double p = r.Uniform();
  while (p > limit && k < 1000) {
    ++k;
    p *= r.Uniform();
  }
  return k;
}

int PickWeighted(Rng& r, std::initializer_list<double> weights) {
  double total = 0;
  for (double w : weights) total += w;
  double u = r.Uniform() * total;
  int i = 0;
  for (double w : weights) {
    if (u < w) return i;
    u -= w;
    ++i;
  }
  return static_cast<int>(weights.size()) - 1;
}

double WrapPi(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}

Matrix3d Rz(double a) {
  Matrix3d m;
  m << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return m;
}
Matrix3d Rx(double a) {
  Matrix3d m;
  m << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return m;
}

// A yaw-rotated box for collision tests.
struct Obb {
  Vector2d c{0, 0};
  Vector2d h{0, 0};
  double cs = 1, sn = 0;
  double z0 = 0, z1 = 0;
  double r = 0;  // footprint bounding radius
};

Obb MakeObb(const Vector3d& centre, const Vector3d& size, double yaw) {
  Obb o;
  o.c = centre.head<2>();
  o.h = 0.5 * size.head<2>();
  o.cs = std::cos(yaw);
  o.sn = std::sin(yaw);
  o.z0 = centre.z() - 0.5 * size.z();
  o.z1 = centre.z() + 0.5 * size.z();
  o.r = o.h.norm();
  return o;
}

// Interpenetration deeper than kEps on every separating axis; touching boxes do not overlap.
bool ObbOverlap(const Obb& a, const Obb& b) {
  constexpr double kEps = 1e-7;
  if (std::min(a.z1, b.z1) - std::max(a.z0, b.z0) <= kEps) return false;
  const Vector2d d = b.c - a.c;
  const double rr = a.r + b.r;
  if (d.squaredNorm() >= rr * rr) return false;
  const Vector2d ax(a.cs, a.sn), ay(-a.sn, a.cs), bx(b.cs, b.sn), by(-b.sn, b.cs);
  const Vector2d axes[4] = {ax, ay, bx, by};
  for (const Vector2d& u : axes) {
    const double ra = a.h.x() * std::abs(ax.dot(u)) + a.h.y() * std::abs(ay.dot(u));
    const double rb = b.h.x() * std::abs(bx.dot(u)) + b.h.y() * std::abs(by.dot(u));
    if (std::abs(d.dot(u)) >= ra + rb - kEps) return false;
  }
  return true;
}

std::vector<Vector2d> Footprint(const Vector3d& c, const Vector3d& s, double yaw) {
  const Vector2d ex = 0.5 * s.x() * Vector2d(std::cos(yaw), std::sin(yaw));
  const Vector2d ey = 0.5 * s.y() * Vector2d(-std::sin(yaw), std::cos(yaw));
  const Vector2d o = c.head<2>();
  return {o - ex - ey, o + ex - ey, o + ex + ey, o - ex + ey};  // counter-clockwise
}

// Sutherland–Hodgman: `subject` clipped by the convex counter-clockwise `clip`.
std::vector<Vector2d> ClipPolygon(std::vector<Vector2d> subject, const std::vector<Vector2d>& clip) {
  for (size_t i = 0; i < clip.size() && !subject.empty(); ++i) {
    const Vector2d a = clip[i], b = clip[(i + 1) % clip.size()];
    auto side = [&](const Vector2d& p) {
      return (b.x() - a.x()) * (p.y() - a.y()) - (b.y() - a.y()) * (p.x() - a.x());
    };
    std::vector<Vector2d> out;
    for (size_t j = 0; j < subject.size(); ++j) {
      const Vector2d p = subject[j], q = subject[(j + 1) % subject.size()];
      const double sp = side(p), sq = side(q);
      if (sp >= 0) out.push_back(p);
      if ((sp >= 0) != (sq >= 0)) out.push_back(p + (q - p) * (sp / (sp - sq)));
    }
    subject = std::move(out);
  }
  return subject;
}

double PolygonArea(const std::vector<Vector2d>& p) {
  double a = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    const Vector2d& u = p[i];
    const Vector2d& v = p[(i + 1) % p.size()];
    a += u.x() * v.y() - v.x() * u.y();
  }
  return 0.5 * std::abs(a);
}

// ---------------------------------------------------------------------------------------------
// Colours and materials. Albedos are linear RGB; the tables below are in display (sRGB-like)
// values because that is how people pick colours.

float ToLinear(float c) { return std::pow(std::clamp(c, 0.0f, 1.0f), 2.2f); }
Vector3f Lin(float r, float g, float b) { return {ToLinear(r), ToLinear(g), ToLinear(b)}; }

Vector3f Hsv(double h, double s, double v) {
  h = std::fmod(h, 1.0) * 6.0;
  const int i = static_cast<int>(h) % 6;
  const double f = h - std::floor(h);
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = v, g = t, b = p;
  switch (i) {
    case 0: r = v, g = t, b = p; break;
    case 1: r = q, g = v, b = p; break;
    case 2: r = p, g = v, b = t; break;
    case 3: r = p, g = q, b = v; break;
    case 4: r = t, g = p, b = v; break;
    default: r = v, g = p, b = q; break;
  }
  return Lin(static_cast<float>(r), static_cast<float>(g), static_cast<float>(b));
}

Vector3f Jitter(Rng& r, const Vector3f& c, double rel) {
  const float k = static_cast<float>(1 + rel * Clamp(r.Normal(), -2, 2));
  Vector3f out;
  for (int i = 0; i < 3; ++i)
    out[i] = std::clamp(c[i] * k * static_cast<float>(1 + 0.3 * rel * Clamp(r.Normal(), -2, 2)),
                        0.0f, 1.0f);
  return out;
}

SynthMaterial Flat(Rng& r, const Vector3f& c, double jitter = 0.05) {
  SynthMaterial m;
  m.albedo_a = Jitter(r, c, jitter);
  m.albedo_b = m.albedo_a * 0.92f;
  m.texture = SynthTexture::kFlat;
  m.scale_m = 0.05f;
  m.seed = static_cast<uint32_t>(r.NextU64());
  return m;
}

SynthMaterial Wood(Rng& r) {
  static const float kTones[][3] = {{0.80f, 0.64f, 0.44f}, {0.66f, 0.47f, 0.28f},
                                    {0.50f, 0.32f, 0.18f}, {0.33f, 0.20f, 0.12f},
                                    {0.58f, 0.30f, 0.18f}, {0.84f, 0.78f, 0.68f}};
  const auto& t = kTones[r.UniformInt(6)];
  SynthMaterial m = Flat(r, Lin(t[0], t[1], t[2]), 0.08);
  m.albedo_b = m.albedo_a * static_cast<float>(r.Uniform(0.55, 0.8));
  m.texture = SynthTexture::kWood;
  m.scale_m = static_cast<float>(r.Uniform(0.03, 0.12));
  m.contrast = static_cast<float>(r.Uniform(0.4, 1.0));
  return m;
}

SynthMaterial Laminate(Rng& r) {
  static const float kTones[][3] = {{0.90f, 0.90f, 0.88f}, {0.86f, 0.83f, 0.74f},
                                    {0.70f, 0.70f, 0.70f}, {0.45f, 0.45f, 0.46f},
                                    {0.14f, 0.14f, 0.15f}, {0.55f, 0.62f, 0.68f}};
  const int k = PickWeighted(r, {4, 2, 2, 1, 1.5, 0.5});
  const auto& t = kTones[k];
  return Flat(r, Lin(t[0], t[1], t[2]), 0.04);
}

SynthMaterial Metal(Rng& r) {
  const float v = static_cast<float>(r.Uniform(0.45, 0.75));
  SynthMaterial m = Flat(r, Lin(v, v, v * 1.03f), 0.03);
  m.texture = SynthTexture::kNoise;
  m.scale_m = 0.01f;
  m.contrast = 0.2f;
  m.albedo_b = m.albedo_a * 0.85f;
  return m;
}

SynthMaterial Fabric(Rng& r, double v_lo = 0.2, double v_hi = 0.75) {
  SynthMaterial m;
  m.albedo_a = Hsv(r.Uniform(), r.Uniform(0.05, 0.55), r.Uniform(v_lo, v_hi));
  m.albedo_b = m.albedo_a * static_cast<float>(r.Uniform(0.7, 0.9));
  m.texture = SynthTexture::kNoise;
  m.scale_m = static_cast<float>(r.Uniform(0.004, 0.02));
  m.contrast = static_cast<float>(r.Uniform(0.3, 0.8));
  m.seed = static_cast<uint32_t>(r.NextU64());
  return m;
}

SynthMaterial Leather(Rng& r) {
  static const float kTones[][3] = {
      {0.12f, 0.10f, 0.09f}, {0.30f, 0.18f, 0.10f}, {0.55f, 0.38f, 0.24f}, {0.75f, 0.72f, 0.66f}};
  const auto& t = kTones[r.UniformInt(4)];
  return Flat(r, Lin(t[0], t[1], t[2]), 0.08);
}

SynthMaterial Stone(Rng& r) {
  static const float kTones[][3] = {{0.12f, 0.12f, 0.12f}, {0.45f, 0.43f, 0.40f},
                                    {0.72f, 0.66f, 0.56f}, {0.88f, 0.87f, 0.85f},
                                    {0.35f, 0.28f, 0.24f}};
  const auto& t = kTones[r.UniformInt(5)];
  SynthMaterial m = Flat(r, Lin(t[0], t[1], t[2]), 0.05);
  m.albedo_b = Jitter(r, m.albedo_a * static_cast<float>(r.Uniform(0.4, 1.6)), 0.1);
  m.texture = SynthTexture::kNoise;
  m.scale_m = static_cast<float>(r.Uniform(0.005, 0.03));
  m.contrast = 1.0f;
  return m;
}

SynthMaterial Porcelain(Rng& r) { return Flat(r, Lin(0.92f, 0.92f, 0.90f), 0.03); }
SynthMaterial Stainless(Rng& r) {
  SynthMaterial m = Metal(r);
  m.albedo_a = Lin(0.68f, 0.69f, 0.70f);
  m.albedo_b = Lin(0.55f, 0.56f, 0.58f);
  m.texture = SynthTexture::kStripesH;
  m.scale_m = 0.004f;
  m.contrast = 0.3f;
  return m;
}

SynthMaterial Paint(Rng& r, double v_lo = 0.7, double v_hi = 0.94) {
  SynthMaterial m;
  m.albedo_a = Hsv(r.Uniform(0.0, 0.2) + (r.Bernoulli(0.3) ? r.Uniform() : 0.0),
                   r.Uniform(0.0, 0.25), r.Uniform(v_lo, v_hi));
  m.albedo_b = m.albedo_a * 0.95f;
  m.texture = SynthTexture::kNoise;
  m.scale_m = 0.2f;
  m.contrast = 0.3f;
  m.seed = static_cast<uint32_t>(r.NextU64());
  return m;
}

SynthMaterial Dark(Rng& r) {
  const float v = static_cast<float>(r.Uniform(0.04, 0.14));
  return Flat(r, Lin(v, v, v * 1.05f), 0.05);
}

SynthMaterial Tiles(Rng& r, double scale_lo, double scale_hi) {
  SynthMaterial m;
  if (r.Bernoulli(0.5)) {
    m.albedo_a = Hsv(r.Uniform(0.05, 0.15), r.Uniform(0, 0.3), r.Uniform(0.55, 0.92));
  } else {
    m.albedo_a = Hsv(r.Uniform(), r.Uniform(0, 0.3), r.Uniform(0.4, 0.9));
  }
  m.albedo_b = m.albedo_a * static_cast<float>(r.Uniform(0.5, 0.8));
  m.texture = SynthTexture::kTiles;
  m.scale_m = static_cast<float>(r.Uniform(scale_lo, scale_hi));
  m.contrast = 1.0f;
  m.seed = static_cast<uint32_t>(r.NextU64());
  return m;
}

// ---------------------------------------------------------------------------------------------
// Objects under construction, in their own frame: x forward (the way the object faces), y to
// its left, z up.

enum SupportKind : int {
  kTop = 1,         // table, cabinet, chest top
  kShelfBoard = 2,  // inside a shelf
  kBedTop = 4,
  kSeat = 8,
  kCounterTop = 16,
  kDeskTop = 32,
};

struct LocalBox {
  Vector3d lo, hi;
  int material;
};
struct LocalSupport {
  Vector2d lo, hi;
  double z;
  int kind;
};

struct Proto {
  std::string raw;
  std::vector<LocalBox> boxes;
  std::vector<LocalSupport> supports;
  Vector3d size{0, 0, 0};

  void Box(double x0, double x1, double y0, double y1, double z0, double z1, int material) {
    boxes.push_back({Vector3d(std::min(x0, x1), std::min(y0, y1), std::min(z0, z1)),
                     Vector3d(std::max(x0, x1), std::max(y0, y1), std::max(z0, z1)), material});
  }
  void Support(double x0, double x1, double y0, double y1, double z, int kind) {
    supports.push_back({Vector2d(std::min(x0, x1), std::min(y0, y1)),
                        Vector2d(std::max(x0, x1), std::max(y0, y1)), z, kind});
  }
  // Moves the footprint's centre to the origin and the bottom to z = 0.
  void Finish() {
    Vector3d lo = boxes.front().lo, hi = boxes.front().hi;
    for (const LocalBox& b : boxes) {
      lo = lo.cwiseMin(b.lo);
      hi = hi.cwiseMax(b.hi);
    }
    const Vector3d shift(-(lo.x() + hi.x()) / 2, -(lo.y() + hi.y()) / 2, -lo.z());
    for (LocalBox& b : boxes) {
      b.lo += shift;
      b.hi += shift;
    }
    for (LocalSupport& s : supports) {
      s.lo += shift.head<2>();
      s.hi += shift.head<2>();
      s.z += shift.z();
    }
    size = hi - lo;
  }
};

struct Pose {
  double x = 0, y = 0, z = 0, yaw = 0;
};

struct Support {
  Vector2d c;
  Vector2d h;
  double yaw;
  double z;
  int kind;
  int object;
};

struct Wall {
  Vector2d origin, t, n;
  double length;
  double yaw;  // heading of n
};

struct WindowInfo {
  int wall;
  double s, width, z0, z1, depth;
};

struct PlacedInfo {
  int object;
  Pose pose;
  Vector3d size;
  int wall;  // -1 = free-standing
};

enum class Layer { kClass, kStructure, kClutter, kRug };

enum class Style {
  kGeneric = holiscene::SynthSceneType::GENERIC,
  kBedroom = holiscene::SynthSceneType::BEDROOM,
  kKitchen = holiscene::SynthSceneType::KITCHEN,
  kLiving = holiscene::SynthSceneType::LIVING,
  kBathroom = holiscene::SynthSceneType::BATHROOM,
  kDining = holiscene::SynthSceneType::DINING,
  kOffice = holiscene::SynthSceneType::OFFICE,
  kClassroom = holiscene::SynthSceneType::CLASSROOM,
  kStore = holiscene::SynthSceneType::STORE,
};

// ---------------------------------------------------------------------------------------------

class SceneBuilder {
 public:
  SceneBuilder(const SynthConfig& cfg, const SynthSceneType& type, Rng rng, SynthScene* scene)
      : cfg_(cfg), type_(type), rng_(rng), s_(*scene), style_(static_cast<Style>(type.style())) {}

  void Build();

 private:
  // --- bookkeeping ---
  int Mat(const SynthMaterial& m) {
    s_.materials.push_back(m);
    return static_cast<int>(s_.materials.size()) - 1;
  }
  int Count(const std::string& raw) const {
    auto it = count_.find(raw);
    return it == count_.end() ? 0 : it->second;
  }
  bool Consume(const std::string& raw) {
    auto it = count_.find(raw);
    if (it == count_.end() || it->second <= 0) return false;
    --it->second;
    return true;
  }
  void Refund(const std::string& raw) { ++count_[raw]; }
  double U(double lo, double hi) { return rng_.Uniform(lo, hi); }
  bool B(double p) { return rng_.Bernoulli(p); }

  // --- geometry helpers ---
  Vector2d WallPoint(int w, double s) const { return walls_[w].origin + walls_[w].t * s; }
  Pose AgainstWall(int w, double s, double depth, double gap, double z) const {
    const Vector2d p = WallPoint(w, s) + walls_[w].n * (gap + depth / 2);
    return {p.x(), p.y(), z, walls_[w].yaw};
  }
  Vector3d ToWorld(const Pose& pose, const Vector3d& local) const {
    const double c = std::cos(pose.yaw), sn = std::sin(pose.yaw);
    return {pose.x + c * local.x() - sn * local.y(), pose.y + sn * local.x() + c * local.y(),
            pose.z + local.z()};
  }
  Vector3d Heading(double yaw) const { return {std::cos(yaw), std::sin(yaw), 0}; }
  bool InRoom(const Obb& o) const;
  bool InView(const Vector3d& p) const;
  bool Fits(const Proto& p, const Pose& pose, Layer layer, bool keepouts) const;
  int Commit(const Proto& p, const Pose& pose, Layer layer, bool force_unlabeled = false);
  // Tries up to `attempts` candidate poses; see SynthConfig.out_of_view_keep_prob.
  int TryPlace(const Proto& p, Layer layer, int attempts,
               const std::function<std::optional<Pose>(int)>& gen, bool keepouts = true);
  std::optional<Pose> WallCandidate(const Vector3d& size, double gap, double z, double corner,
                                    int wall = -1);
  std::optional<Pose> FreeCandidate(const Vector3d& size, double central);
  std::optional<Pose> SupportCandidate(const Vector3d& size, int kinds, double back_bias,
                                       bool any_yaw, double max_support_z = 1e9);
  double RandomYaw() {
    if (B(0.6)) return static_cast<double>(rng_.UniformInt(4)) * kPi / 2 + rng_.Normal() * 3 * kDeg;
    return U(-kPi, kPi);
  }

  // --- the room ---
  void SampleRoom();
  void AddShell();
  void AddLights();
  void PlaceCamera();
  void SampleCounts();
  void PlaceDoors();
  void PlaceWindows();
  void DressWindow(const WindowInfo& w);

  // --- builders (materials chosen inside) ---
  Proto MakeChair(int variant);
  Proto MakeTable(const std::string& raw, int kind);
  Proto MakeBed();
  Proto MakeHeadboard(double width);
  Proto MakeSofa();
  Proto MakeShelf(const std::string& raw);
  Proto MakeCabinet(int variant, double w = 0, double d = 0, double h = 0, int mat = -1);
  Proto MakeChest(const std::string& raw);
  Proto MakeRefrigerator();
  Proto MakeOven(const std::string& raw, double w, double d, double h);
  Proto MakeMicrowave();
  Proto MakeToilet();
  Proto MakePedestalSink();
  Proto MakeBathtub();
  Proto MakeMantel();
  Proto MakeBoard(const std::string& raw, bool large);
  Proto MakeMonitor();
  Proto MakePrinter();
  Proto MakeClutter(const std::string& raw, bool small);
  Proto MakeBooksRow(double length, double depth, double max_h);
  int CabinetMaterial();
  int TableMaterial();

  // --- placement steps ---
  void PlaceRugs();
  void PlaceMantels();
  void PlaceBathtubs();
  void PlaceCounterRuns();
  bool BuildRun(int wall, double s0, double len, double depth, double height, bool kitchen);
  void PlaceBeds();
  void PlaceSofas();
  void PlaceToilets();
  void PlaceStandaloneSinks();
  void PlaceRefrigerators();
  void PlaceOvens();
  void PlaceWallStorage();
  void PlaceDesks();
  void PlaceTables();
  void PlaceCoffeeTables();
  void PlaceChairs();
  int PlaceChairFacing(const PlacedInfo& target, double side_yaw, double lateral, int variant);
  void PlaceBoards();
  void PlaceOnSupports(const std::string& raw, int kinds, double back_bias);
  void FillShelves();
  void PlaceClutter();
  void PlaceOneClutter(const std::string& raw);
  void AddPillows(const PlacedInfo& host, bool bed);
  void AddKeyboard(const Pose& pose, const Vector3d& size);

  const SynthConfig& cfg_;
  const SynthSceneType& type_;
  Rng rng_;
  SynthScene& s_;
  Style style_;
  Wall walls_[4];
  int camera_wall_ = 0;
  std::map<std::string, int> count_;
  std::vector<Obb> solids_;        // cuboids of class objects, doors, windows
  std::vector<Obb> keepouts_;      // door swings, the camera's standing space
  std::vector<Obb> parts_;         // every part but the room shell
  std::vector<Obb> clutter_parts_; // parts of clutter (not rugs): class objects avoid them too
  std::vector<Support> supports_;
  std::vector<WindowInfo> windows_;
  std::vector<PlacedInfo> tables_, desks_, sofas_, coffee_tables_, beds_, shelves_;
  int wall_material_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Placement machinery.

bool SceneBuilder::InRoom(const Obb& o) const {
  constexpr double kTol = 1e-9;
  const double ex = std::abs(o.cs) * o.h.x() + std::abs(o.sn) * o.h.y();
  const double ey = std::abs(o.sn) * o.h.x() + std::abs(o.cs) * o.h.y();
  return o.c.x() - ex >= -kTol && o.c.x() + ex <= s_.width + kTol && o.c.y() - ey >= -kTol &&
         o.c.y() + ey <= s_.depth + kTol && o.z0 >= -kTol && o.z1 <= s_.height + kTol;
}

bool SceneBuilder::InView(const Vector3d& p) const {
  const SynthCameraPose& c = s_.camera;
  const Vector3d q = c.room_from_camera.transpose() * (p - c.position);
  if (q.z() < 0.3) return false;
  const double u = c.fx * q.x() / q.z() + c.cx, v = c.fy * q.y() / q.z() + c.cy;
  return u >= 0 && u <= c.width - 1 && v >= 0 && v <= c.height - 1;
}

bool SceneBuilder::Fits(const Proto& p, const Pose& pose, Layer layer, bool keepouts) const {
  const Vector3d centre = ToWorld(pose, Vector3d(0, 0, p.size.z() / 2));
  const Obb box = MakeObb(centre, p.size, pose.yaw);
  if (!InRoom(box)) return false;
  if (layer == Layer::kClass || layer == Layer::kStructure) {
    for (const Obb& o : solids_)
      if (ObbOverlap(box, o)) return false;
    if (keepouts)
      for (const Obb& o : keepouts_)
        if (ObbOverlap(box, o)) return false;
    for (const Obb& o : clutter_parts_)
      if (ObbOverlap(box, o)) return false;
    return true;
  }
  for (const Obb& o : keepouts_)
    if (ObbOverlap(box, o)) return false;
  for (const LocalBox& b : p.boxes) {
    const Vector3d c = ToWorld(pose, (b.lo + b.hi) / 2);
    const Obb part = MakeObb(c, b.hi - b.lo, pose.yaw);
    for (const Obb& o : parts_)
      if (ObbOverlap(part, o)) return false;
  }
  return true;
}

int SceneBuilder::Commit(const Proto& p, const Pose& pose, Layer layer, bool force_unlabeled) {
  SynthObject obj;
  obj.raw_name = p.raw;
  obj.label = SynthLabelOf(p.raw);
  obj.class_index = SynthClassOfLabel(obj.label);
  const bool clutter = layer == Layer::kClutter || layer == Layer::kRug;
  if (clutter && (force_unlabeled || rng_.Bernoulli(cfg_.unlabeled_clutter_prob()))) obj.label = 0;
  if (clutter) obj.class_index = -1;
  obj.centre = ToWorld(pose, Vector3d(0, 0, p.size.z() / 2));
  obj.size = p.size;
  obj.yaw = WrapPi(pose.yaw);
  obj.first_part = static_cast<int>(s_.parts.size());
  obj.num_parts = static_cast<int>(p.boxes.size());
  const int index = static_cast<int>(s_.objects.size());
  for (const LocalBox& b : p.boxes) {
    SynthPart part;
    part.centre = ToWorld(pose, (b.lo + b.hi) / 2);
    part.half_size = (b.hi - b.lo) / 2;
    part.yaw = obj.yaw;
    part.material = b.material;
    part.object = index;
    s_.parts.push_back(part);
    const Obb o = MakeObb(part.centre, 2 * part.half_size, part.yaw);
    parts_.push_back(o);
    if (layer == Layer::kClutter) clutter_parts_.push_back(o);
  }
  if (!clutter) solids_.push_back(MakeObb(obj.centre, obj.size, obj.yaw));
  for (const LocalSupport& ls : p.supports) {
    Support sp;
    sp.c = ToWorld(pose, Vector3d((ls.lo.x() + ls.hi.x()) / 2, (ls.lo.y() + ls.hi.y()) / 2, 0))
               .head<2>();
    sp.h = (ls.hi - ls.lo) / 2;
    sp.yaw = obj.yaw;
    sp.z = pose.z + ls.z;
    sp.kind = ls.kind;
    sp.object = index;
    if (sp.h.x() > 0.03 && sp.h.y() > 0.03) supports_.push_back(sp);
  }
  s_.objects.push_back(std::move(obj));
  return index;
}

int SceneBuilder::TryPlace(const Proto& p, Layer layer, int attempts,
                           const std::function<std::optional<Pose>(int)>& gen, bool keepouts) {
  for (int a = 0; a < attempts; ++a) {
    const std::optional<Pose> pose = gen(a);
    if (!pose || !Fits(p, *pose, layer, keepouts)) continue;
    const Vector3d centre = ToWorld(*pose, Vector3d(0, 0, p.size.z() / 2));
    if (InView(centre) || rng_.Bernoulli(cfg_.out_of_view_keep_prob()))
      return Commit(p, *pose, layer);
  }
  return -1;
}

std::optional<Pose> SceneBuilder::WallCandidate(const Vector3d& size, double gap, double z,
                                                double corner, int wall) {
  const int w = wall >= 0 ? wall : static_cast<int>(rng_.UniformInt(4));
  const double len = walls_[w].length;
  if (len < size.y() + 0.02) return std::nullopt;
  double s;
  if (B(corner)) {
    s = B(0.5) ? size.y() / 2 + 0.01 : len - size.y() / 2 - 0.01;
  } else {
    s = U(size.y() / 2 + 0.01, len - size.y() / 2 - 0.01);
  }
  return AgainstWall(w, s, size.x(), gap, z);
}

std::optional<Pose> SceneBuilder::FreeCandidate(const Vector3d& size, double central) {
  const double r = 0.5 * std::hypot(size.x(), size.y());
  Pose p;
  if (B(central)) {
    p.x = s_.width / 2 + rng_.Normal() * 0.2 * s_.width;
    p.y = s_.depth / 2 + rng_.Normal() * 0.2 * s_.depth;
  } else {
    if (s_.width < 2 * r || s_.depth < 2 * r) return std::nullopt;
    p.x = U(std::min(r, s_.width / 2), std::max(s_.width - r, s_.width / 2));
    p.y = U(std::min(r, s_.depth / 2), std::max(s_.depth - r, s_.depth / 2));
  }
  p.yaw = RandomYaw();
  return p;
}

std::optional<Pose> SceneBuilder::SupportCandidate(const Vector3d& size, int kinds,
                                                   double back_bias, bool any_yaw,
                                                   double max_support_z) {
  std::vector<int> eligible;
  for (size_t i = 0; i < supports_.size(); ++i)
    if ((supports_[i].kind & kinds) && supports_[i].z <= max_support_z)
      eligible.push_back(static_cast<int>(i));
  if (eligible.empty()) return std::nullopt;
  const Support& sp = supports_[eligible[rng_.UniformInt(eligible.size())]];
  double dyaw = rng_.Normal() * 8 * kDeg;
  if (any_yaw) dyaw = B(0.5) ? static_cast<double>(rng_.UniformInt(4)) * kPi / 2 + dyaw
                             : U(-kPi, kPi);
  const double c = std::abs(std::cos(dyaw)), sn = std::abs(std::sin(dyaw));
  const double ex = c * size.x() / 2 + sn * size.y() / 2;
  const double ey = sn * size.x() / 2 + c * size.y() / 2;
  if (ex > sp.h.x() || ey > sp.h.y()) return std::nullopt;
  double lx = U(-(sp.h.x() - ex), sp.h.x() - ex);
  if (B(back_bias)) lx = -(sp.h.x() - ex) + U(0, std::min(0.08, 2 * (sp.h.x() - ex)));
  const double ly = U(-(sp.h.y() - ey), sp.h.y() - ey);
  const double cs = std::cos(sp.yaw), ss = std::sin(sp.yaw);
  Pose p;
  p.x = sp.c.x() + cs * lx - ss * ly;
  p.y = sp.c.y() + ss * lx + cs * ly;
  p.z = sp.z;
  p.yaw = sp.yaw + dyaw;
  return p;
}

// ---------------------------------------------------------------------------------------------
// The room.

void SceneBuilder::SampleRoom() {
  double wmax = cfg_.room_width_max_m(), dmax = cfg_.room_depth_max_m();
  if (type_.room_size_max_m() > 0) {
    wmax = std::max(cfg_.room_width_min_m(), std::min(wmax, type_.room_size_max_m()));
    dmax = std::max(cfg_.room_depth_min_m(), std::min(dmax, type_.room_size_max_m()));
  }
  s_.width = U(cfg_.room_width_min_m(), wmax);
  s_.depth = U(cfg_.room_depth_min_m(), dmax);
  s_.height = U(cfg_.room_height_min_m(), cfg_.room_height_max_m());
  const double W = s_.width, D = s_.depth;
  walls_[0] = {{0, 0}, {1, 0}, {0, 1}, W, kPi / 2};
  walls_[1] = {{W, 0}, {0, 1}, {-1, 0}, D, kPi};
  walls_[2] = {{W, D}, {-1, 0}, {0, -1}, W, -kPi / 2};
  walls_[3] = {{0, D}, {0, -1}, {1, 0}, D, 0};
}

void SceneBuilder::AddShell() {
  const double W = s_.width, D = s_.depth, H = s_.height, t = 0.1;
  // Floor.
  int floor_mat;
  const bool wet = style_ == Style::kKitchen || style_ == Style::kBathroom;
  const int kind = wet ? PickWeighted(rng_, {0.15, 0.05, 0.8}) : PickWeighted(rng_, {0.45, 0.4, 0.15});
  if (kind == 0) {
    SynthMaterial m = Wood(rng_);
    m.texture = SynthTexture::kPlanks;
    m.scale_m = static_cast<float>(U(0.1, 0.22));
    floor_mat = Mat(m);
  } else if (kind == 1) {
    floor_mat = Mat(Fabric(rng_, 0.2, 0.65));
  } else {
    floor_mat = Mat(Tiles(rng_, 0.25, 0.6));
  }
  wall_material_ = (style_ == Style::kBathroom && B(0.5)) ? Mat(Tiles(rng_, 0.1, 0.3))
                                                          : Mat(Paint(rng_));
  const int ceiling_mat = Mat(Flat(rng_, Lin(0.92f, 0.92f, 0.9f), 0.03));
  auto shell = [&](const char* raw, const Vector3d& lo, const Vector3d& hi, int mat) {
    SynthObject obj;
    obj.raw_name = raw;
    obj.label = SynthLabelOf(raw);
    obj.centre = (lo + hi) / 2;
    obj.size = hi - lo;
    obj.first_part = static_cast<int>(s_.parts.size());
    obj.num_parts = 1;
    SynthPart part;
    part.centre = obj.centre;
    part.half_size = obj.size / 2;
    part.material = mat;
    part.object = static_cast<int>(s_.objects.size());
    s_.parts.push_back(part);
    s_.objects.push_back(obj);
  };
  shell("floor", {-t, -t, -t}, {W + t, D + t, 0}, floor_mat);
  shell("wall", {-t, -t, -t}, {W + t, 0, H + t}, wall_material_);
  shell("wall", {W, -t, -t}, {W + t, D + t, H + t}, wall_material_);
  shell("wall", {-t, D, -t}, {W + t, D + t, H + t}, wall_material_);
  shell("wall", {-t, -t, -t}, {0, D + t, H + t}, wall_material_);
  shell("ceiling", {-t, -t, H}, {W + t, D + t, H + t}, ceiling_mat);
  // Baseboards belong to their wall; furniture stands 2 cm off the walls, clear of them.
  if (B(0.6)) {
    const int mat = B(0.6) ? Mat(Flat(rng_, Lin(0.9f, 0.9f, 0.88f))) : Mat(Wood(rng_));
    const double bh = U(0.06, 0.12), bt = 0.012;
    for (int w = 0; w < 4; ++w) {
      Proto p;
      p.raw = "wall";
      p.Box(0, bt, -walls_[w].length / 2, walls_[w].length / 2, 0, bh, mat);
      p.Finish();
      const Pose pose = AgainstWall(w, walls_[w].length / 2, bt, 0, 0);
      // Part of wall object w (index 1 + w), so it is labelled and numbered with it.
      for (const LocalBox& b : p.boxes) {
        SynthPart part;
        part.centre = ToWorld(pose, (b.lo + b.hi) / 2);
        part.half_size = (b.hi - b.lo) / 2;
        part.yaw = pose.yaw;
        part.material = mat;
        part.object = 1 + w;
        s_.parts.push_back(part);
        parts_.push_back(MakeObb(part.centre, 2 * part.half_size, part.yaw));
      }
    }
  }
}

void SceneBuilder::AddLights() {
  const int n = cfg_.lights_min() +
                static_cast<int>(rng_.UniformInt(cfg_.lights_max() - cfg_.lights_min() + 1));
  for (int i = 0; i < n; ++i) {
    SynthLight l;
    l.position = Vector3d(U(0.15, 0.85) * s_.width, U(0.15, 0.85) * s_.depth,
                          s_.height - U(0.05, 0.4));
    l.intensity = static_cast<float>(U(0.7, 1.3) / std::sqrt(static_cast<double>(n)));
    const float warm = static_cast<float>(U(0, 0.25));
    l.colour = Vector3f(1.0f, 1.0f - 0.4f * warm, 1.0f - warm);
    s_.lights.push_back(l);
  }
  s_.ambient = static_cast<float>(U(cfg_.ambient_min(), cfg_.ambient_max()));
}

void SceneBuilder::PlaceCamera() {
  SynthCameraPose& c = s_.camera;
  c.width = cfg_.width();
  c.height = cfg_.height();
  SynthScaledIntrinsics(cfg_, &c.fx, &c.fy, &c.cx, &c.cy);
  camera_wall_ = static_cast<int>(rng_.UniformInt(4));
  const Wall& w = walls_[camera_wall_];
  const double extent = (camera_wall_ % 2 == 0) ? s_.depth : s_.width;
  const double dist = std::min(U(cfg_.camera_wall_distance_min_m(), cfg_.camera_wall_distance_max_m()),
                               0.4 * extent);
  const double s = U(0.25, 0.75) * w.length;
  const Vector2d xy = WallPoint(camera_wall_, s) + w.n * dist;
  // People photograph a room across its middle: aim at a point in its far half, then keep the
  // heading within the configured spread of the back wall's normal.
  const Vector2d target = WallPoint(camera_wall_, U(0.15, 0.85) * w.length) + w.n * U(0.55, 0.95) * extent;
  const double spread = cfg_.camera_yaw_spread_deg() * kDeg;
  const double aim = WrapPi(std::atan2(target.y() - xy.y(), target.x() - xy.x()) - w.yaw);
  c.yaw = WrapPi(w.yaw + Clamp(aim + U(-0.15, 0.15) * spread, -spread, spread));
  c.pitch = U(cfg_.camera_pitch_min_deg(), cfg_.camera_pitch_max_deg()) * kDeg;
  c.roll = U(-cfg_.camera_roll_max_deg(), cfg_.camera_roll_max_deg()) * kDeg;
  const double h = std::min(U(cfg_.camera_height_min_m(), cfg_.camera_height_max_m()),
                            s_.height - 0.1);
  c.position = Vector3d(xy.x(), xy.y(), h);
  Matrix3d base;  // camera (x right, y down, z forward) -> room at yaw 0: (-y, -z, +x)
  base << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  c.room_from_camera = Rz(c.yaw) * base * Rx(c.pitch) * Rz(c.roll);
  // The photographer's standing space: nothing stands there or just in front of the lens.
  const Vector2d fwd(std::cos(c.yaw), std::sin(c.yaw));
  const Vector2d centre = xy + 0.15 * fwd;
  keepouts_.push_back(
      MakeObb(Vector3d(centre.x(), centre.y(), s_.height / 2), Vector3d(0.8, 0.7, s_.height), c.yaw));
}

void SceneBuilder::SampleCounts() {
  for (const holiscene::SynthSceneObject& o : type_.objects()) {
    int n = 0;
    if (rng_.Bernoulli(o.probability())) n = 1 + Poisson(rng_, o.mean_count() - 1);
    count_[o.name()] = std::min(n, 40);
  }
}

void SceneBuilder::PlaceDoors() {
  int n = B(0.85) ? 1 : 0;
  if (B(0.25)) ++n;
  for (int i = 0; i < n; ++i) {
    const double width = U(0.78, 0.95), height = std::min(U(1.98, 2.12), s_.height - 0.1);
    const int panel = B(0.55) ? Mat(Wood(rng_)) : Mat(Paint(rng_, 0.75, 0.95));
    const int casing = B(0.6) ? Mat(Flat(rng_, Lin(0.9f, 0.9f, 0.88f))) : panel;
    const int handle = Mat(Metal(rng_));
    Proto p;
    p.raw = "door";
    const double ct = 0.07;  // casing width
    p.Box(0, 0.03, -width / 2, width / 2, 0, height, panel);
    p.Box(0, 0.02, -width / 2 - ct, -width / 2, 0, height + ct, casing);
    p.Box(0, 0.02, width / 2, width / 2 + ct, 0, height + ct, casing);
    p.Box(0, 0.02, -width / 2 - ct, width / 2 + ct, height, height + ct, casing);
    const double hy = (B(0.5) ? 1 : -1) * (width / 2 - 0.08);
    p.Box(0.03, 0.08, hy - 0.06, hy + 0.06, 0.95, 1.0, handle);
    p.Finish();
    const int obj = TryPlace(p, Layer::kStructure, 30, [&](int) {
      return WallCandidate(p.size, 0, 0, 0.3);
    }, false);
    if (obj < 0) continue;
    const SynthObject& o = s_.objects[obj];
    const Vector2d n2(std::cos(o.yaw), std::sin(o.yaw));
    const Vector2d c = o.centre.head<2>() + n2 * (o.size.x() / 2 + 0.45);
    keepouts_.push_back(MakeObb(Vector3d(c.x(), c.y(), 1.05), Vector3d(0.9, width + 0.1, 2.1), o.yaw));
  }
}

void SceneBuilder::PlaceWindows() {
  int n = type_.windows_mean() < 1 ? (B(type_.windows_mean()) ? 1 : 0)
                                   : 1 + Poisson(rng_, type_.windows_mean() - 1);
  // Enough windows for the blinds and curtains the room has (a curtain pair dresses one).
  n = std::max({n, Count("blinds"), (Count("curtain") + 1) / 2});
  const int max_windows = 6;
  n = std::min(n, max_windows);
  int attempts_left = 3 * max_windows;
  const int frame_mat = B(0.7) ? Mat(Flat(rng_, Lin(0.92f, 0.92f, 0.9f))) : Mat(Wood(rng_));
  const bool night = B(0.2);
  while (static_cast<int>(windows_.size()) < n && attempts_left-- > 0) {
    const double width = U(0.6, 1.8);
    const double sill = U(0.6, 1.0);
    const double top = std::min(sill + U(1.0, 1.6), s_.height - 0.25);
    if (top - sill < 0.5) break;
    SynthMaterial glass;
    if (night) {
      glass = Flat(rng_, Lin(0.05f, 0.06f, 0.1f));
    } else {
      glass = Flat(rng_, Lin(0.5f, 0.55f, 0.6f));
      const float e = static_cast<float>(U(1.2, 3.0));
      glass.emission = Vector3f(0.85f, 0.92f, 1.0f) * e;
      glass.texture = SynthTexture::kNoise;
      glass.scale_m = 0.3f;
      glass.contrast = 0.5f;
    }
    glass.ir_absorbing = true;
    const int glass_mat = Mat(glass);
    Proto p;
    p.raw = "window";
    const double f = U(0.04, 0.07), depth = 0.06;
    const double h = top - sill;
    p.Box(0, 0.015, -width / 2, width / 2, 0, h, glass_mat);
    p.Box(0, depth, -width / 2, -width / 2 + f, 0, h, frame_mat);
    p.Box(0, depth, width / 2 - f, width / 2, 0, h, frame_mat);
    p.Box(0, depth, -width / 2, width / 2, h - f, h, frame_mat);
    p.Box(0, depth + 0.03, -width / 2 - 0.03, width / 2 + 0.03, 0, f, frame_mat);  // sill
    if (width > 1.0 && B(0.6)) p.Box(0, depth * 0.7, -0.02, 0.02, 0, h, frame_mat);
    if (B(0.4)) p.Box(0, depth * 0.7, -width / 2, width / 2, h * 0.55, h * 0.55 + 0.04, frame_mat);
    p.Finish();
    // Windows are kept apart so that curtains fit beside them.
    Proto spaced = p;
    spaced.boxes.front().lo.y() -= 0.35;
    spaced.boxes.front().hi.y() += 0.35;
    spaced.size.y() += 0.7;
    std::optional<Pose> chosen;
    for (int a = 0; a < 20 && !chosen; ++a) {
      auto pose = WallCandidate(spaced.size, 0, sill, 0.0);
      if (!pose || !Fits(spaced, *pose, Layer::kStructure, false)) continue;
      if (InView(ToWorld(*pose, Vector3d(0, 0, h / 2))) || B(cfg_.out_of_view_keep_prob()))
        chosen = pose;
    }
    if (!chosen) continue;
    Commit(p, *chosen, Layer::kStructure);
    // Recover the wall and position along it from the pose.
    int w = 0;
    for (int k = 0; k < 4; ++k)
      if (std::abs(WrapPi(walls_[k].yaw - chosen->yaw)) < 1e-6) w = k;
    const Vector2d rel = Vector2d(chosen->x, chosen->y) - walls_[w].origin;
    WindowInfo info{w, rel.dot(walls_[w].t), width, sill, top, p.size.x()};
    windows_.push_back(info);
  }
}

void SceneBuilder::DressWindow(const WindowInfo& win) {
  double front = win.depth;  // distance from the wall already taken
  if (Consume("blinds")) {
    static const float kTones[][3] = {{0.92f, 0.91f, 0.88f}, {0.85f, 0.78f, 0.64f},
                                      {0.6f, 0.45f, 0.3f}, {0.55f, 0.55f, 0.56f}};
    const auto& t = kTones[PickWeighted(rng_, {4, 2, 1.5, 1})];
    SynthMaterial m = Flat(rng_, Lin(t[0], t[1], t[2]));
    m.albedo_b = m.albedo_a * 0.6f;
    m.texture = SynthTexture::kStripesH;
    m.scale_m = static_cast<float>(U(0.025, 0.05));
    m.contrast = 0.8f;
    const int mat = Mat(m);
    const int rail = Mat(Flat(rng_, m.albedo_a));
    const double width = win.width + U(0.02, 0.1);
    const double top = std::min(win.z1 + U(0.03, 0.1), s_.height - 0.02);
    const double drop = (win.z1 - win.z0) * (B(0.6) ? U(0.85, 1.0) : U(0.25, 0.85));
    const double bt = U(0.02, 0.04);
    Proto p;
    p.raw = "blinds";
    p.Box(0, bt, -width / 2, width / 2, top - drop, top - 0.04, mat);
    p.Box(0, bt + 0.01, -width / 2, width / 2, top - 0.04, top, rail);
    p.Box(0, bt + 0.005, -width / 2, width / 2, top - drop - 0.02, top - drop, rail);
    p.Finish();
    const Pose pose = AgainstWall(win.wall, win.s, p.size.x(), front + 0.003, top - p.size.z());
    if (Fits(p, pose, Layer::kClass, false)) {
      Commit(p, pose, Layer::kClass);
      front += p.size.x() + 0.003;
    } else {
      Refund("blinds");
    }
  }
  if (Count("curtain") > 0) {
    const int panels = (Count("curtain") >= 2 && B(0.65)) ? 2 : 1;
    SynthMaterial m = Fabric(rng_, 0.25, 0.85);
    m.texture = SynthTexture::kFolds;
    m.scale_m = static_cast<float>(U(0.08, 0.16));
    m.contrast = 0.6f;
    const int mat = Mat(m);
    const double top = std::min(win.z1 + U(0.1, 0.3), s_.height - 0.02);
    const double sill_length = std::max(0.01, win.z0 - U(0.0, 0.2));
    const double first_bottom = B(0.6) ? 0.01 : sill_length;
    const double ct = U(0.04, 0.08);
    for (int k = 0; k < panels; ++k) {
      const double pw = panels == 2 ? U(0.3, 0.5) + U(0, 0.3) * win.width
                                    : U(0.4, 1.0) * win.width;
      // Panels cover the window's sides, overlapping its edge by a random amount.
      const double sign = panels == 2 ? (k == 0 ? -1.0 : 1.0) : (B(0.5) ? -1.0 : 1.0);
      const double overlap = U(0.05, 0.45) * pw;
      const double s = win.s + sign * (win.width / 2 + pw / 2 - overlap);
      if (s - pw / 2 <= 0 || s + pw / 2 >= walls_[win.wall].length) continue;
      // Furniture under the window leaves room for short curtains only.
      for (double bottom : {first_bottom, sill_length}) {
        Proto p;
        p.raw = "curtain";
        p.Box(0, ct, -pw / 2, pw / 2, bottom, top, mat);
        p.Finish();
        const Pose pose = AgainstWall(win.wall, s, p.size.x(), front + 0.01, bottom);
        if (Fits(p, pose, Layer::kClass, false) && Consume("curtain")) {
          Commit(p, pose, Layer::kClass);
          break;
        }
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Builders.

int SceneBuilder::CabinetMaterial() {
  const int k = PickWeighted(rng_, {0.55, 0.35, 0.10});
  return k == 0 ? Mat(Wood(rng_)) : k == 1 ? Mat(Laminate(rng_)) : Mat(Metal(rng_));
}

int SceneBuilder::TableMaterial() {
  const int k = PickWeighted(rng_, {0.65, 0.2, 0.08, 0.07});
  return k == 0 ? Mat(Wood(rng_)) : k == 1 ? Mat(Laminate(rng_)) : k == 2 ? Mat(Stone(rng_))
                                                                       : Mat(Metal(rng_));
}

Proto SceneBuilder::MakeChair(int variant) {
  Proto p;
  p.raw = "chair";
  if (variant < 0) variant = PickWeighted(rng_, {0.55, 0.3, 0.15});
  const int k = PickWeighted(rng_, {0.45, 0.15, 0.15, 0.25});
  const int frame = k == 0 ? Mat(Wood(rng_)) : k == 1 ? Mat(Metal(rng_))
                  : k == 2 ? Mat(Laminate(rng_)) : Mat(Leather(rng_));
  const int seat = B(0.4) ? Mat(Fabric(rng_)) : frame;
  if (variant == 0) {  // four legs, seat, back
    const double L = Vary(rng_, 0.52, 0.08), W = Vary(rng_, 0.48, 0.08);
    const double H = Vary(rng_, 0.86, 0.06), sh = Vary(rng_, 0.46, 0.04);
    const double lt = U(0.03, 0.05), st = U(0.03, 0.06), bt = U(0.03, 0.05);
    for (int i = 0; i < 4; ++i) {
      const double x = (i & 1) ? L / 2 - lt : -L / 2, y = (i & 2) ? W / 2 - lt : -W / 2;
      p.Box(x, x + lt, y, y + lt, 0, sh - st, frame);
    }
    p.Box(-L / 2, L / 2, -W / 2, W / 2, sh - st, sh, seat);
    if (B(0.5)) {
      p.Box(-L / 2, -L / 2 + bt, -W / 2, W / 2, sh, H, seat);
    } else {
      p.Box(-L / 2, -L / 2 + bt, -W / 2, -W / 2 + lt, sh, H, frame);
      p.Box(-L / 2, -L / 2 + bt, W / 2 - lt, W / 2, sh, H, frame);
      p.Box(-L / 2, -L / 2 + bt, -W / 2, W / 2, H - U(0.12, 0.3), H, seat);
    }
  } else if (variant == 1) {  // office chair
    const double L = Vary(rng_, 0.6, 0.06), W = Vary(rng_, 0.58, 0.06);
    const double H = Vary(rng_, 0.95, 0.08), sh = Vary(rng_, 0.48, 0.04);
    const int base = Mat(B(0.7) ? Dark(rng_) : Metal(rng_));
    const int cushion = B(0.6) ? Mat(Dark(rng_)) : Mat(Fabric(rng_, 0.1, 0.5));
    p.Box(-L / 2, L / 2, -0.03, 0.03, 0.02, 0.07, base);
    p.Box(-0.03, 0.03, -W / 2, W / 2, 0.02, 0.07, base);
    p.Box(-0.025, 0.025, -0.025, 0.025, 0.07, sh - 0.08, base);
    p.Box(-L / 2 + 0.04, L / 2 - 0.02, -W / 2 + 0.03, W / 2 - 0.03, sh - 0.08, sh, cushion);
    p.Box(-L / 2 + 0.04, -L / 2 + 0.08, -0.03, 0.03, sh - 0.08, sh + 0.12, base);
    p.Box(-L / 2, -L / 2 + 0.07, -W / 2 + 0.06, W / 2 - 0.06, sh + 0.1, H, cushion);
    if (B(0.6)) {
      for (double sgn : {-1.0, 1.0}) {
        const double y0 = sgn * (W / 2 - 0.03), y1 = sgn * W / 2;
        p.Box(-0.1, -0.06, y0, y1, sh, sh + 0.2, base);
        p.Box(-0.15, 0.15, y0, y1, sh + 0.2, sh + 0.23, base);
      }
    }
  } else {  // upholstered armchair: NYU calls these chairs too
    const double L = Vary(rng_, 0.82, 0.08), W = Vary(rng_, 0.8, 0.08);
    const double H = Vary(rng_, 0.88, 0.06), sh = Vary(rng_, 0.44, 0.04);
    const int up = B(0.7) ? Mat(Fabric(rng_)) : Mat(Leather(rng_));
    const double aw = U(0.1, 0.2), bt = U(0.15, 0.22), leg = B(0.5) ? 0.08 : 0.0;
    if (leg > 0)
      for (int i = 0; i < 4; ++i) {
        const double x = (i & 1) ? L / 2 - 0.04 : -L / 2, y = (i & 2) ? W / 2 - 0.04 : -W / 2;
        p.Box(x, x + 0.04, y, y + 0.04, 0, leg, frame);
      }
    p.Box(-L / 2 + bt, L / 2, -W / 2 + aw, W / 2 - aw, leg, sh, up);
    p.Box(-L / 2, -L / 2 + bt, -W / 2, W / 2, leg, H, up);
    p.Box(-L / 2, L / 2, -W / 2, -W / 2 + aw, leg, sh + U(0.12, 0.25), up);
    p.Box(-L / 2, L / 2, W / 2 - aw, W / 2, leg, sh + U(0.12, 0.25), up);
  }
  p.Finish();
  return p;
}

// kind: 0 dining, 1 coffee, 2 side, 3 desk
Proto SceneBuilder::MakeTable(const std::string& raw, int kind) {
  Proto p;
  p.raw = raw;
  const int top = TableMaterial();
  const int leg_mat = B(0.7) ? top : Mat(Metal(rng_));
  double L, W, H;
  switch (kind) {
    case 1: L = Vary(rng_, 0.6, 0.12), W = Vary(rng_, 1.1, 0.15), H = Vary(rng_, 0.45, 0.07); break;
    case 2: L = Vary(rng_, 0.5, 0.1), W = Vary(rng_, 0.55, 0.1), H = Vary(rng_, 0.6, 0.08); break;
    case 3: L = Vary(rng_, 0.695, 0.1), W = Vary(rng_, 1.346, 0.16), H = Vary(rng_, 0.736, 0.03); break;
    default: L = Vary(rng_, 0.85, 0.14), W = Vary(rng_, 1.35, 0.18), H = Vary(rng_, 0.74, 0.03); break;
  }
  if (kind == 0 && B(0.3)) L = W = Vary(rng_, 0.95, 0.1);  // square tables
  const double tt = U(0.025, 0.05), lt = U(0.035, 0.07), in = U(0.02, 0.08);
  p.Box(-L / 2, L / 2, -W / 2, W / 2, H - tt, H, top);
  const int legs = kind == 3 ? PickWeighted(rng_, {0.4, 0.3, 0.3}) : 0;
  if (legs == 0) {
    for (int i = 0; i < 4; ++i) {
      const double x = (i & 1) ? L / 2 - in - lt : -L / 2 + in;
      const double y = (i & 2) ? W / 2 - in - lt : -W / 2 + in;
      p.Box(x, x + lt, y, y + lt, 0, H - tt, leg_mat);
    }
    if (kind == 1 && B(0.4)) p.Box(-L / 2 + in, L / 2 - in, -W / 2 + in, W / 2 - in, 0.08, 0.1, top);
  } else {
    const double pt = U(0.02, 0.035);
    p.Box(-L / 2 + 0.02, L / 2 - 0.02, W / 2 - pt - 0.01, W / 2 - 0.01, 0, H - tt, leg_mat);
    if (legs == 1) {
      p.Box(-L / 2 + 0.02, L / 2 - 0.02, -W / 2 + 0.01, -W / 2 + 0.01 + pt, 0, H - tt, leg_mat);
    } else {  // drawer pedestal on one side
      const double pw = U(0.38, 0.45);
      const int front = B(0.5) ? top : Mat(Laminate(rng_));
      p.Box(-L / 2 + 0.02, L / 2 - 0.03, -W / 2 + 0.01, -W / 2 + 0.01 + pw, 0, H - tt, top);
      const int n = 2 + static_cast<int>(rng_.UniformInt(2));
      const double dh = (H - tt - 0.06) / n;
      for (int i = 0; i < n; ++i)
        p.Box(L / 2 - 0.03, L / 2 - 0.015, -W / 2 + 0.015, -W / 2 + pw + 0.005, 0.05 + i * dh,
              0.05 + (i + 1) * dh - 0.006, front);
    }
    p.Box(-L / 2 + 0.02, -L / 2 + 0.04, -W / 2 + 0.05, W / 2 - 0.05, H * 0.35, H - tt, leg_mat);
  }
  p.Support(-L / 2, L / 2, -W / 2, W / 2, H, kind == 3 ? (kTop | kDeskTop) : kTop);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeBed() {
  Proto p;
  p.raw = "bed";
  static const double kWidths[] = {0.95, 1.4, 1.55, 1.85};
  const int k = PickWeighted(rng_, {0.25, 0.3, 0.3, 0.15});
  const double W = Vary(rng_, kWidths[k], 0.03), L = Vary(rng_, 2.05 + 0.05 * (k == 3), 0.03);
  const double base_h = U(0.2, 0.38), mh = U(0.15, 0.28);
  const int frame = B(0.6) ? Mat(Wood(rng_)) : Mat(Fabric(rng_));
  const int mattress = Mat(Fabric(rng_, 0.7, 0.95));
  const double leg = B(0.4) ? U(0.05, 0.15) : 0.0;
  if (leg > 0)
    for (int i = 0; i < 4; ++i) {
      const double x = (i & 1) ? L / 2 - 0.06 : -L / 2, y = (i & 2) ? W / 2 - 0.06 : -W / 2;
      p.Box(x, x + 0.06, y, y + 0.06, 0, leg, frame);
    }
  p.Box(-L / 2, L / 2, -W / 2, W / 2, leg, base_h, frame);
  const double top = base_h + mh;
  p.Box(-L / 2 + 0.02, L / 2 - 0.02, -W / 2 + 0.02, W / 2 - 0.02, base_h, top, mattress);
  double duvet_top = top;
  if (B(0.8)) {
    const int duvet = Mat(Fabric(rng_, 0.3, 0.9));
    const double x0 = -L / 2 + U(0.35, 0.6);
    duvet_top = top + U(0.02, 0.06);
    p.Box(x0, L / 2 + 0.01, -W / 2 - 0.02, W / 2 + 0.02, top - U(0.12, 0.3), duvet_top, duvet);
    p.Support(x0 + 0.05, L / 2 - 0.05, -W / 2 + 0.05, W / 2 - 0.05, duvet_top, kBedTop);
  }
  if (B(0.2)) p.Box(L / 2 + 0.01, L / 2 + 0.05, -W / 2 - 0.02, W / 2 + 0.02, 0, top + U(0, 0.25), frame);
  // Pillows go at the head end.
  p.Support(-L / 2 + 0.03, -L / 2 + 0.33, -W / 2 + 0.05, W / 2 - 0.05, top, kBedTop);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeHeadboard(double width) {
  Proto p;
  p.raw = "headboard";
  const int k = PickWeighted(rng_, {0.5, 0.35, 0.15});
  const int mat = k == 0 ? Mat(Wood(rng_)) : k == 1 ? Mat(Fabric(rng_)) : Mat(Leather(rng_));
  const double t = U(0.04, 0.1), h = U(0.9, 1.35), w = width + U(0.0, 0.1);
  if (B(0.3)) {  // posts and panel
    p.Box(0, t, -w / 2, -w / 2 + 0.07, 0, h, mat);
    p.Box(0, t, w / 2 - 0.07, w / 2, 0, h, mat);
    p.Box(0, t * 0.7, -w / 2 + 0.07, w / 2 - 0.07, h * 0.45, h - 0.05, mat);
  } else {
    p.Box(0, t, -w / 2, w / 2, 0, h, mat);
  }
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeSofa() {
  Proto p;
  p.raw = "sofa";
  const double W = Clamp(Vary(rng_, 1.87, 0.18), 1.1, 2.8), L = Vary(rng_, 0.92, 0.06);
  const double H = Vary(rng_, 0.84, 0.06), sh = U(0.4, 0.47);
  const double aw = U(0.1, 0.25), ah = U(0.55, 0.7), bt = U(0.15, 0.25);
  const int up = B(0.75) ? Mat(Fabric(rng_)) : Mat(Leather(rng_));
  const int cushion = B(0.7) ? up : Mat(Fabric(rng_));
  const double leg = B(0.5) ? 0.08 : 0.0;
  if (leg > 0) {
    const int lm = Mat(Dark(rng_));
    for (int i = 0; i < 4; ++i) {
      const double x = (i & 1) ? L / 2 - 0.05 : -L / 2, y = (i & 2) ? W / 2 - 0.05 : -W / 2;
      p.Box(x, x + 0.05, y, y + 0.05, 0, leg, lm);
    }
  }
  p.Box(-L / 2 + bt, L / 2, -W / 2 + aw, W / 2 - aw, leg, sh - 0.1, up);
  const int seats = W > 1.6 ? 3 : 2;
  const double cw = (W - 2 * aw) / seats;
  for (int i = 0; i < seats; ++i)
    p.Box(-L / 2 + bt, L / 2, -W / 2 + aw + i * cw + 0.005, -W / 2 + aw + (i + 1) * cw - 0.005,
          sh - 0.1, sh, cushion);
  p.Box(-L / 2, -L / 2 + bt, -W / 2, W / 2, leg, H, up);
  p.Box(-L / 2, L / 2, -W / 2, -W / 2 + aw, leg, ah, up);
  p.Box(-L / 2, L / 2, W / 2 - aw, W / 2, leg, ah, up);
  if (B(0.5))
    for (int i = 0; i < seats; ++i)
      p.Box(-L / 2 + bt, -L / 2 + bt + 0.12, -W / 2 + aw + i * cw + 0.01,
            -W / 2 + aw + (i + 1) * cw - 0.01, sh, H - 0.08, cushion);
  p.Support(-L / 2 + bt + 0.13, L / 2 - 0.1, -W / 2 + aw, W / 2 - aw, sh, kSeat);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeShelf(const std::string& raw) {
  Proto p;
  p.raw = raw;
  const int k = PickWeighted(rng_, {0.6, 0.25, 0.15});
  const int mat = k == 0 ? Mat(Wood(rng_)) : k == 1 ? Mat(Laminate(rng_)) : Mat(Metal(rng_));
  double L = Vary(rng_, 0.405, 0.12), W = Vary(rng_, 1.071, 0.2), H = Vary(rng_, 1.689, 0.15);
  if (raw == "shelves" && B(0.4)) H = U(0.8, 1.2), W = U(0.8, 1.6);
  if (style_ == Style::kStore) H = std::max(H, U(1.7, 2.2));
  H = std::min(H, s_.height - 0.1);
  const double t = U(0.015, 0.03);
  const double plinth = raw == "bookshelf" ? U(0.05, 0.1) : U(0.0, 0.15);
  const bool open = raw == "shelves" && B(0.5);
  if (open) {  // four posts and boards
    const double pt = U(0.025, 0.04);
    for (int i = 0; i < 4; ++i) {
      const double x = (i & 1) ? L / 2 - pt : -L / 2, y = (i & 2) ? W / 2 - pt : -W / 2;
      p.Box(x, x + pt, y, y + pt, 0, H, mat);
    }
  } else {
    p.Box(-L / 2, L / 2, -W / 2, -W / 2 + t, 0, H, mat);
    p.Box(-L / 2, L / 2, W / 2 - t, W / 2, 0, H, mat);
    p.Box(-L / 2, -L / 2 + 0.01, -W / 2 + t, W / 2 - t, 0, H, mat);  // back
    p.Box(-L / 2, L / 2, -W / 2 + t, W / 2 - t, H - t, H, mat);
    if (plinth > 0) p.Box(L / 2 - 0.02, L / 2, -W / 2 + t, W / 2 - t, 0, plinth, mat);
  }
  const double inner_y = open ? W / 2 : W / 2 - t;
  const double x0 = open ? -L / 2 : -L / 2 + 0.01;
  const int boards = std::max(2, static_cast<int>(std::round((H - plinth) / U(0.28, 0.4))));
  const double pitch = (H - plinth) / boards;
  for (int i = 0; i < boards; ++i) {
    const double z = plinth + i * pitch;
    p.Box(x0, L / 2, -inner_y, inner_y, z, z + t, mat);
    p.Support(x0, L / 2, -inner_y, inner_y, z + t, kShelfBoard);
  }
  if (H < 1.6) p.Support(-L / 2, L / 2, -W / 2, W / 2, H, kTop);
  p.Finish();
  return p;
}

// variant: 0 base, 1 tall, 2 wall-mounted, 3 filing, 4 sideboard
Proto SceneBuilder::MakeCabinet(int variant, double w, double d, double h, int mat) {
  Proto p;
  p.raw = "cabinet";
  if (mat < 0) mat = CabinetMaterial();
  if (w <= 0) {
    switch (variant) {
      case 1: d = Vary(rng_, 0.58, 0.06), w = Vary(rng_, 0.95, 0.25), h = Vary(rng_, 1.95, 0.08); break;
      case 2: d = Vary(rng_, 0.34, 0.05), w = Vary(rng_, 0.75, 0.2), h = Vary(rng_, 0.72, 0.1); break;
      case 3: d = Vary(rng_, 0.62, 0.04), w = Vary(rng_, 0.46, 0.06), h = 0.72 + 0.3 * rng_.UniformInt(3); break;
      case 4: d = Vary(rng_, 0.45, 0.08), w = Vary(rng_, 1.4, 0.2), h = Vary(rng_, 0.75, 0.12); break;
      default: d = Vary(rng_, 0.58, 0.05), w = Vary(rng_, 0.75, 0.3), h = Vary(rng_, 0.86, 0.04); break;
    }
    h = std::min(h, s_.height - 0.1);
  }
  const int front = B(0.7) ? mat : Mat(Laminate(rng_));
  const int handle = Mat(B(0.6) ? Metal(rng_) : Dark(rng_));
  const double ft = 0.018;
  p.Box(-d / 2, d / 2 - ft, -w / 2, w / 2, 0, h, mat);
  const double kick = (variant == 0 || variant == 1 || variant == 4) ? U(0.0, 0.1) : 0.0;
  const double fx0 = d / 2 - ft, fx1 = d / 2;
  if (variant == 3) {  // drawers
    const int n = std::max(2, static_cast<int>(std::round(h / 0.33)));
    const double dh = (h - 0.02) / n;
    for (int i = 0; i < n; ++i) {
      const double z0 = 0.01 + i * dh, z1 = z0 + dh - 0.006;
      p.Box(fx0, fx1, -w / 2 + 0.01, w / 2 - 0.01, z0, z1, front);
      p.Box(fx1, fx1 + 0.02, -0.06, 0.06, z1 - 0.06, z1 - 0.04, handle);
    }
  } else {
    const int doors = w > 0.55 ? 2 : 1;
    const double dw = (w - 0.01) / doors;
    const bool drawer = (variant == 0 || variant == 4) && B(0.4);
    const double z_top = drawer ? h - 0.17 : h - 0.01;
    for (int i = 0; i < doors; ++i) {
      const double y0 = -w / 2 + 0.005 + i * dw, y1 = y0 + dw - 0.004;
      p.Box(fx0, fx1, y0, y1, kick + 0.005, z_top, front);
      const double hy = doors == 2 ? (i == 0 ? y1 - 0.04 : y0 + 0.03) : y1 - 0.04;
      const double hz = variant == 2 ? kick + 0.08 : z_top - 0.15;
      p.Box(fx1, fx1 + 0.02, hy, hy + 0.015, hz, hz + 0.1, handle);
      if (drawer) {
        p.Box(fx0, fx1, y0, y1, h - 0.16, h - 0.01, front);
        p.Box(fx1, fx1 + 0.02, (y0 + y1) / 2 - 0.05, (y0 + y1) / 2 + 0.05, h - 0.09, h - 0.075,
              handle);
      }
    }
  }
  if (variant != 1 && variant != 2) p.Support(-d / 2, d / 2, -w / 2, w / 2, h, kTop);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeChest(const std::string& raw) {
  Proto p;
  p.raw = raw;
  const int k = PickWeighted(rng_, {0.7, 0.25, 0.05});
  const int mat = k == 0 ? Mat(Wood(rng_)) : k == 1 ? Mat(Laminate(rng_)) : Mat(Metal(rng_));
  const int front = B(0.75) ? mat : Mat(Laminate(rng_));
  const int knob = Mat(B(0.5) ? Metal(rng_) : Dark(rng_));
  double L, W, H;
  int rows, cols = 1;
  if (raw == "night stand") {
    L = Vary(rng_, 0.501, 0.1), W = Vary(rng_, 0.632, 0.14), H = Vary(rng_, 0.683, 0.1);
    rows = 1 + static_cast<int>(rng_.UniformInt(3));
  } else if (raw == "dresser") {
    L = Vary(rng_, 0.529, 0.08), W = Vary(rng_, 1.003, 0.18), H = Vary(rng_, 1.1, 0.16);
    rows = 3 + static_cast<int>(rng_.UniformInt(3));
    cols = W > 1.0 && B(0.5) ? 2 : 1;
  } else {
    L = Vary(rng_, 0.5, 0.08), W = Vary(rng_, 0.9, 0.15), H = Vary(rng_, 0.62, 0.15);
    rows = static_cast<int>(rng_.UniformInt(3));
  }
  const double ft = 0.016;
  const double leg = B(0.35) ? U(0.05, 0.15) : 0.0;
  if (leg > 0)
    for (int i = 0; i < 4; ++i) {
      const double x = (i & 1) ? L / 2 - ft - 0.04 : -L / 2, y = (i & 2) ? W / 2 - 0.04 : -W / 2;
      p.Box(x, x + 0.04, y, y + 0.04, 0, leg, mat);
    }
  p.Box(-L / 2, L / 2 - ft, -W / 2, W / 2, leg, H - 0.03, mat);
  p.Box(-L / 2, L / 2 + 0.01, -W / 2 - 0.01, W / 2 + 0.01, H - 0.03, H, mat);  // top
  if (rows > 0) {
    const double zb = leg + 0.03, dh = (H - 0.035 - zb) / rows, cw = (W - 0.02) / cols;
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < cols; ++j) {
        const double z0 = zb + i * dh, z1 = z0 + dh - 0.008;
        const double y0 = -W / 2 + 0.01 + j * cw, y1 = y0 + cw - 0.006;
        p.Box(L / 2 - ft, L / 2, y0, y1, z0, z1, front);
        const double yc = (y0 + y1) / 2;
        p.Box(L / 2, L / 2 + 0.02, yc - 0.04, yc + 0.04, (z0 + z1) / 2 - 0.01, (z0 + z1) / 2 + 0.01,
              knob);
      }
  }
  p.Support(-L / 2, L / 2, -W / 2, W / 2, H, kTop);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeRefrigerator() {
  Proto p;
  p.raw = "refridgerator";
  const int k = PickWeighted(rng_, {0.5, 0.35, 0.15});
  const int mat = k == 0 ? Mat(Porcelain(rng_)) : k == 1 ? Mat(Stainless(rng_)) : Mat(Dark(rng_));
  const int handle = Mat(B(0.5) ? Metal(rng_) : Dark(rng_));
  const double L = Vary(rng_, 0.72, 0.05), W = Vary(rng_, 0.76, 0.1);
  const double H = std::min(Vary(rng_, 1.75, 0.06), s_.height - 0.1);
  const double ft = 0.04;
  p.Box(-L / 2, L / 2 - ft, -W / 2, W / 2, 0, H, mat);
  if (B(0.7)) {  // freezer on top
    const double zs = H * U(0.6, 0.7);
    p.Box(L / 2 - ft, L / 2, -W / 2, W / 2, 0.06, zs, mat);
    p.Box(L / 2 - ft, L / 2, -W / 2, W / 2, zs + 0.01, H - 0.01, mat);
    p.Box(L / 2, L / 2 + 0.04, W / 2 - 0.07, W / 2 - 0.04, zs - 0.5, zs - 0.1, handle);
    p.Box(L / 2, L / 2 + 0.04, W / 2 - 0.07, W / 2 - 0.04, zs + 0.06, zs + 0.3, handle);
  } else {  // side by side
    p.Box(L / 2 - ft, L / 2, -W / 2, -0.005, 0.06, H - 0.01, mat);
    p.Box(L / 2 - ft, L / 2, 0.005, W / 2, 0.06, H - 0.01, mat);
    p.Box(L / 2, L / 2 + 0.04, -0.05, -0.03, H * 0.35, H * 0.75, handle);
    p.Box(L / 2, L / 2 + 0.04, 0.03, 0.05, H * 0.35, H * 0.75, handle);
  }
  p.Support(-L / 2, L / 2 - ft, -W / 2, W / 2, H, kTop);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeOven(const std::string& raw, double w, double d, double h) {
  Proto p;
  p.raw = raw;
  const int k = PickWeighted(rng_, {0.4, 0.35, 0.25});
  const int mat = k == 0 ? Mat(Stainless(rng_)) : k == 1 ? Mat(Porcelain(rng_)) : Mat(Dark(rng_));
  const int glass = Mat(Flat(rng_, Lin(0.05f, 0.05f, 0.06f)));
  const int burner = Mat(Dark(rng_));
  if (w <= 0) w = B(0.6) ? 0.6 : 0.76, d = Vary(rng_, 0.63, 0.03), h = Vary(rng_, 0.91, 0.02);
  p.Box(-d / 2, d / 2 - 0.03, -w / 2, w / 2, 0, h, mat);
  p.Box(d / 2 - 0.03, d / 2, -w / 2 + 0.01, w / 2 - 0.01, 0.12, h - 0.18, mat);  // door
  p.Box(d / 2, d / 2 + 0.004, -w / 2 + 0.08, w / 2 - 0.08, 0.25, h - 0.3, glass);
  p.Box(d / 2, d / 2 + 0.04, -w / 2 + 0.08, w / 2 - 0.08, h - 0.22, h - 0.2, mat);  // handle
  p.Box(d / 2 - 0.03, d / 2, -w / 2 + 0.01, w / 2 - 0.01, h - 0.15, h - 0.02, burner);  // controls
  for (int i = 0; i < 4; ++i) {
    const double x = (i & 1) ? d / 4 : -d / 4, y = (i & 2) ? w / 4 : -w / 4;
    p.Box(x - 0.09, x + 0.09, y - 0.09, y + 0.09, h, h + 0.012, burner);
  }
  if (raw == "stove" && B(0.5)) p.Box(-d / 2, -d / 2 + 0.06, -w / 2, w / 2, h, h + 0.12, mat);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeMicrowave() {
  Proto p;
  p.raw = "microwave";
  const int k = PickWeighted(rng_, {0.4, 0.3, 0.3});
  const int mat = k == 0 ? Mat(Dark(rng_)) : k == 1 ? Mat(Porcelain(rng_)) : Mat(Stainless(rng_));
  const int glass = Mat(Flat(rng_, Lin(0.04f, 0.04f, 0.05f)));
  const int panel = Mat(B(0.5) ? Dark(rng_) : Metal(rng_));
  const double L = Vary(rng_, 0.38, 0.08), W = Vary(rng_, 0.5, 0.08), H = Vary(rng_, 0.3, 0.08);
  p.Box(-L / 2, L / 2, -W / 2, W / 2, 0, H, mat);
  p.Box(L / 2, L / 2 + 0.01, -W / 2 + 0.02, W / 2 - 0.14, 0.03, H - 0.03, mat);
  p.Box(L / 2 + 0.01, L / 2 + 0.012, -W / 2 + 0.06, W / 2 - 0.2, 0.06, H - 0.06, glass);
  p.Box(L / 2, L / 2 + 0.008, W / 2 - 0.13, W / 2 - 0.02, 0.03, H - 0.03, panel);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeToilet() {
  Proto p;
  p.raw = "toilet";
  const int mat = B(0.9) ? Mat(Porcelain(rng_)) : Mat(Laminate(rng_));
  const int seat = B(0.8) ? mat : Mat(Wood(rng_));
  const double L = Vary(rng_, 0.699, 0.05), W = Vary(rng_, 0.454, 0.05), H = Vary(rng_, 0.756, 0.05);
  const double bw = W * 0.8;
  p.Box(-L / 2, -L / 2 + 0.2, -W / 2, W / 2, H * 0.52, H, mat);  // tank
  p.Box(-L / 2 + 0.14, L / 2, -bw / 2, bw / 2, 0.18, 0.4, mat);   // bowl
  p.Box(-L / 2 + 0.2, L / 2 - 0.15, -0.12, 0.12, 0, 0.18, mat);   // pedestal
  p.Box(-L / 2 + 0.2, L / 2 + 0.01, -bw / 2 - 0.01, bw / 2 + 0.01, 0.4, 0.43, seat);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakePedestalSink() {
  Proto p;
  p.raw = "sink";
  const int mat = Mat(Porcelain(rng_));
  const double L = Vary(rng_, 0.46, 0.06), W = Vary(rng_, 0.56, 0.08), H = Vary(rng_, 0.85, 0.03);
  const double bd = U(0.14, 0.2), t = 0.03;
  p.Box(-L / 2, -L / 2 + 0.18, -0.1, 0.1, 0, H - bd, mat);
  p.Box(-L / 2, L / 2, -W / 2, W / 2, H - bd, H - bd + 0.03, mat);  // basin bottom
  p.Box(-L / 2, -L / 2 + 0.08, -W / 2, W / 2, H - bd, H, mat);      // back rim
  p.Box(L / 2 - t, L / 2, -W / 2, W / 2, H - bd, H, mat);
  p.Box(-L / 2, L / 2, -W / 2, -W / 2 + t, H - bd, H, mat);
  p.Box(-L / 2, L / 2, W / 2 - t, W / 2, H - bd, H, mat);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeBathtub() {
  Proto p;
  p.raw = "bathtub";
  const int mat = B(0.9) ? Mat(Porcelain(rng_)) : Mat(Laminate(rng_));
  const double L = Vary(rng_, 0.766, 0.06), W = Clamp(Vary(rng_, 1.55, 0.08), 1.2, 1.9);
  const double H = Vary(rng_, 0.5, 0.08), t = U(0.07, 0.12);
  p.Box(-L / 2, L / 2, -W / 2, W / 2, 0, 0.14, mat);
  p.Box(L / 2 - t, L / 2, -W / 2, W / 2, 0, H, mat);
  p.Box(-L / 2, -L / 2 + t, -W / 2, W / 2, 0, H, mat);
  p.Box(-L / 2, L / 2, -W / 2, -W / 2 + t, 0, H, mat);
  p.Box(-L / 2, L / 2, W / 2 - t, W / 2, 0, H, mat);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeMantel() {
  Proto p;
  p.raw = "mantel";
  const int k = PickWeighted(rng_, {0.4, 0.3, 0.3});
  const int mat = k == 0 ? Mat(Paint(rng_, 0.8, 0.95)) : k == 1 ? Mat(Stone(rng_)) : Mat(Wood(rng_));
  const int firebox = Mat(Dark(rng_));
  const double W = Vary(rng_, 1.6, 0.12), L = Vary(rng_, 0.3, 0.12), H = Vary(rng_, 1.2, 0.08);
  const double pw = U(0.2, 0.32), st = U(0.04, 0.08), open_h = H * U(0.6, 0.75);
  p.Box(-L / 2, L / 2 - 0.04, -W / 2, -W / 2 + pw, 0, H - st, mat);
  p.Box(-L / 2, L / 2 - 0.04, W / 2 - pw, W / 2, 0, H - st, mat);
  p.Box(-L / 2, L / 2 - 0.04, -W / 2 + pw, W / 2 - pw, open_h, H - st, mat);
  p.Box(-L / 2, -L / 2 + 0.03, -W / 2 + pw, W / 2 - pw, 0, open_h, firebox);
  p.Box(-L / 2, L / 2, -W / 2 - 0.05, W / 2 + 0.05, H - st, H, mat);
  if (B(0.5)) p.Box(-L / 2, L / 2 + 0.25, -W / 2, W / 2, 0, 0.04, mat);  // hearth
  p.Support(-L / 2, L / 2, -W / 2 - 0.05, W / 2 + 0.05, H, kTop);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeBoard(const std::string& raw, bool large) {
  Proto p;
  p.raw = raw;
  int face;
  if (raw == "whiteboard") {
    face = Mat(Flat(rng_, Lin(0.93f, 0.93f, 0.93f), 0.03));
  } else if (raw == "blackboard") {
    face = B(0.6) ? Mat(Flat(rng_, Lin(0.12f, 0.2f, 0.15f))) : Mat(Flat(rng_, Lin(0.1f, 0.1f, 0.1f)));
    s_.materials[face].texture = SynthTexture::kNoise;
    s_.materials[face].scale_m = 0.05f;
    s_.materials[face].contrast = 0.4f;
  } else {
    const int k = PickWeighted(rng_, {0.4, 0.3, 0.3});
    if (k == 0) {
      SynthMaterial m = Flat(rng_, Lin(0.62f, 0.45f, 0.3f));
      m.albedo_b = m.albedo_a * 0.7f;
      m.texture = SynthTexture::kNoise;
      m.scale_m = 0.006f;
      m.contrast = 1;
      face = Mat(m);
    } else if (k == 1) {
      face = Mat(Flat(rng_, Lin(0.9f, 0.9f, 0.88f)));
    } else {
      face = Mat(Dark(rng_));
    }
  }
  const int frame = B(0.7) ? Mat(Metal(rng_)) : Mat(Wood(rng_));
  const double W = large ? U(2.4, 4.0) : Vary(rng_, 1.5, 0.3);
  const double H = large ? U(1.1, 1.3) : Vary(rng_, 1.0, 0.2);
  const double t = 0.015, f = 0.025;
  p.Box(0, t, -W / 2, W / 2, 0, H, face);
  p.Box(0, t + 0.01, -W / 2 - f, -W / 2, -f, H + f, frame);
  p.Box(0, t + 0.01, W / 2, W / 2 + f, -f, H + f, frame);
  p.Box(0, t + 0.01, -W / 2, W / 2, H, H + f, frame);
  p.Box(0, t + 0.01, -W / 2, W / 2, -f, 0, frame);
  if (raw == "whiteboard" && B(0.6)) p.Box(0, 0.07, -W / 3, W / 3, -f - 0.02, -f, frame);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeMonitor() {
  Proto p;
  p.raw = "monitor";
  const int k = PickWeighted(rng_, {0.7, 0.2, 0.1});
  const int casing = k == 0 ? Mat(Dark(rng_)) : k == 1 ? Mat(Metal(rng_)) : Mat(Laminate(rng_));
  SynthMaterial screen = Flat(rng_, Lin(0.03f, 0.03f, 0.04f));
  if (B(0.3)) {
    screen.emission = Hsv(U(0.5, 0.7), U(0.1, 0.5), 1.0) * static_cast<float>(U(0.4, 1.2));
    screen.texture = SynthTexture::kStripesH;
    screen.albedo_b = screen.albedo_a * 3.0f;
    screen.scale_m = 0.03f;
  }
  const int scr = Mat(screen);
  const double W = Vary(rng_, 0.55, 0.15), H = W * U(0.56, 0.78), t = U(0.02, 0.05);
  const double z0 = U(0.08, 0.15);
  p.Box(-0.12, 0.08, -0.12, 0.12, 0, 0.015, casing);
  p.Box(-0.06, -0.03, -0.03, 0.03, 0.015, z0 + 0.08, casing);
  p.Box(-0.03, -0.03 + t, -W / 2, W / 2, z0, z0 + H, casing);
  p.Box(-0.03 + t, -0.03 + t + 0.003, -W / 2 + 0.015, W / 2 - 0.015, z0 + 0.015, z0 + H - 0.015, scr);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakePrinter() {
  Proto p;
  p.raw = "printer";
  const int k = PickWeighted(rng_, {0.4, 0.35, 0.25});
  const int mat = k == 0 ? Mat(Flat(rng_, Lin(0.7f, 0.7f, 0.68f))) : k == 1 ? Mat(Dark(rng_))
                                                                          : Mat(Porcelain(rng_));
  const int dark = Mat(Dark(rng_));
  const double L = Vary(rng_, 0.42, 0.12), W = Vary(rng_, 0.45, 0.12), H = Vary(rng_, 0.28, 0.2);
  p.Box(-L / 2, L / 2, -W / 2, W / 2, 0, H, mat);
  p.Box(-L / 2 + 0.02, L / 2 - 0.02, -W / 2 + 0.02, W / 2 - 0.02, H, H + 0.02, B(0.5) ? dark : mat);
  p.Box(L / 2, L / 2 + 0.002, -W / 2 + 0.06, W / 2 - 0.06, H * 0.45, H * 0.6, dark);
  p.Box(L / 2, L / 2 + U(0.06, 0.15), -W / 2 + 0.08, W / 2 - 0.08, H * 0.4, H * 0.42, mat);
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeBooksRow(double length, double depth, double max_h) {
  Proto p;
  p.raw = "books";
  double y = -length / 2;
  std::array<int, 5> mats{};
  for (int& m : mats) m = Mat(Flat(rng_, Hsv(U(0, 1), U(0.2, 0.8), U(0.15, 0.85)), 0.1));
  while (y < length / 2 - 0.02) {
    const double t = U(0.015, 0.06);
    const double h = std::min(max_h, U(0.16, 0.32));
    const double d = std::min(depth, U(0.14, 0.26));
    p.Box(-depth / 2, -depth / 2 + d, y, std::min(y + t, length / 2), 0, h, mats[rng_.UniformInt(5)]);
    y += t + (B(0.1) ? U(0.01, 0.08) : 0.0);
  }
  p.Finish();
  return p;
}

Proto SceneBuilder::MakeClutter(const std::string& raw, bool small) {
  Proto p;
  p.raw = raw;
  auto box = [&](double l, double w, double h, int m) { p.Box(-l / 2, l / 2, -w / 2, w / 2, 0, h, m); };
  if (raw == "box") {
    const int m = B(0.7) ? Mat(Flat(rng_, Lin(0.62f, 0.47f, 0.32f), 0.1)) : Mat(Laminate(rng_));
    const double s = small ? U(0.08, 0.3) : U(0.2, 0.6);
    box(s * U(0.7, 1.3), s * U(0.7, 1.3), s * U(0.5, 1.1), m);
  } else if (raw == "pillow") {
    box(U(0.3, 0.45), U(0.4, 0.7), U(0.1, 0.18), Mat(Fabric(rng_, 0.4, 0.95)));
  } else if (raw == "lamp") {
    const int base = Mat(B(0.5) ? Metal(rng_) : Dark(rng_));
    SynthMaterial shade_m = Fabric(rng_, 0.7, 0.95);
    shade_m.emission = Vector3f(1.0f, 0.85f, 0.6f) * static_cast<float>(B(0.5) ? U(0.2, 0.8) : 0.0);
    const int shade = Mat(shade_m);
    const bool floor = !small;
    const double h = floor ? U(1.3, 1.7) : U(0.35, 0.6), sw = floor ? U(0.3, 0.45) : U(0.2, 0.35);
    box(sw * 0.7, sw * 0.7, 0.03, base);
    p.Box(-0.015, 0.015, -0.015, 0.015, 0.03, h - sw * 0.6, base);
    p.Box(-sw / 2, sw / 2, -sw / 2, sw / 2, h - sw * 0.8, h, shade);
  } else if (raw == "books") {
    const int n = 1 + static_cast<int>(rng_.UniformInt(5));
    const double l = U(0.15, 0.25), w = U(0.2, 0.3);
    double z = 0;
    for (int i = 0; i < n; ++i) {
      const double t = U(0.02, 0.05);
      const double jl = l * U(0.85, 1.0), jw = w * U(0.85, 1.0);
      p.Box(-jl / 2, jl / 2, -jw / 2, jw / 2, z, z + t,
            Mat(Flat(rng_, Hsv(U(0, 1), U(0.2, 0.8), U(0.2, 0.9)), 0.1)));
      z += t;
    }
  } else if (raw == "bottle") {
    const double r = U(0.03, 0.05), h = U(0.15, 0.32);
    const int m = Mat(Flat(rng_, Hsv(U(0, 1), U(0.2, 0.9), U(0.2, 0.9)), 0.1));
    box(2 * r, 2 * r, h * 0.75, m);
    p.Box(-r / 3, r / 3, -r / 3, r / 3, h * 0.75, h, m);
  } else if (raw == "cup" || raw == "vase") {
    const double s = raw == "cup" ? U(0.07, 0.1) : U(0.1, 0.18);
    box(s, s, raw == "cup" ? U(0.08, 0.12) : U(0.2, 0.4),
        Mat(Flat(rng_, Hsv(U(0, 1), U(0, 0.7), U(0.3, 0.95)))));
  } else if (raw == "bowl") {
    box(U(0.12, 0.25), U(0.12, 0.25), U(0.05, 0.1), Mat(Flat(rng_, Hsv(U(0, 1), U(0, 0.5), U(0.4, 0.95)))));
  } else if (raw == "paper") {
    box(U(0.21, 0.3), U(0.21, 0.42), U(0.002, 0.02), Mat(Flat(rng_, Lin(0.93f, 0.93f, 0.9f))));
  } else if (raw == "bag") {
    box(U(0.15, 0.3), U(0.3, 0.5), U(0.25, 0.5), Mat(B(0.5) ? Fabric(rng_, 0.1, 0.6) : Leather(rng_)));
  } else if (raw == "basket" || raw == "garbage bin") {
    const int m = raw == "basket" ? Mat(Wood(rng_)) : Mat(B(0.5) ? Metal(rng_) : Laminate(rng_));
    const double s = U(0.25, 0.4), h = U(0.25, 0.5), t = 0.015;
    p.Box(-s / 2, s / 2, -s / 2, s / 2, 0, 0.02, m);
    p.Box(-s / 2, -s / 2 + t, -s / 2, s / 2, 0, h, m);
    p.Box(s / 2 - t, s / 2, -s / 2, s / 2, 0, h, m);
    p.Box(-s / 2, s / 2, -s / 2, -s / 2 + t, 0, h, m);
    p.Box(-s / 2, s / 2, s / 2 - t, s / 2, 0, h, m);
  } else if (raw == "plant") {
    const int pot = Mat(B(0.5) ? Flat(rng_, Lin(0.6f, 0.35f, 0.25f)) : Laminate(rng_));
    SynthMaterial leaf = Flat(rng_, Lin(0.25f, 0.45f, 0.15f), 0.15);
    leaf.albedo_b = Lin(0.08f, 0.2f, 0.05f);
    leaf.texture = SynthTexture::kNoise;
    leaf.scale_m = 0.02f;
    leaf.contrast = 1;
    const int lm = Mat(leaf);
    const double s = small ? U(0.1, 0.18) : U(0.18, 0.3), h = small ? U(0.2, 0.4) : U(0.5, 1.2);
    box(s, s, s * 0.9, pot);
    p.Box(-s * 0.9, s * 0.9, -s * 0.9, s * 0.9, s * 0.9, h, lm);
  } else if (raw == "picture" || raw == "mirror" || raw == "clock") {
    const double w = raw == "clock" ? U(0.25, 0.4) : raw == "mirror" ? U(0.5, 1.0) : U(0.25, 1.0);
    const double h = raw == "clock" ? w : w * U(0.6, 1.4);
    SynthMaterial face;
    if (raw == "mirror") {
      face = Flat(rng_, Lin(0.55f, 0.58f, 0.6f));
      face.texture = SynthTexture::kNoise;
      face.scale_m = 0.1f;
      face.contrast = 1;
      face.albedo_b = Lin(0.25f, 0.25f, 0.28f);
      face.ir_absorbing = true;
    } else if (raw == "clock") {
      face = Flat(rng_, Lin(0.92f, 0.92f, 0.9f));
    } else {
      face = Fabric(rng_, 0.2, 0.9);
      face.texture = SynthTexture::kNoise;
      face.scale_m = static_cast<float>(U(0.02, 0.15));
      face.albedo_b = Hsv(U(0, 1), U(0, 0.8), U(0.1, 0.9));
      face.contrast = 1;
    }
    const int fm = Mat(face);
    const int frame = Mat(B(0.5) ? Wood(rng_) : Dark(rng_));
    p.Box(0, 0.02, -w / 2, w / 2, 0, h, frame);
    p.Box(0.02, 0.025, -w / 2 + 0.03, w / 2 - 0.03, 0.03, h - 0.03, fm);
  } else if (raw == "towel") {
    box(U(0.02, 0.05), U(0.3, 0.6), U(0.4, 0.8), Mat(Fabric(rng_, 0.4, 0.95)));
  } else if (raw == "keyboard") {
    box(U(0.13, 0.18), U(0.4, 0.48), 0.025, Mat(B(0.7) ? Dark(rng_) : Laminate(rng_)));
  } else if (raw == "laptop") {
    const int m = Mat(B(0.5) ? Dark(rng_) : Metal(rng_));
    const double l = U(0.22, 0.26), w = U(0.3, 0.38);
    box(l, w, 0.02, m);
    p.Box(-l / 2, -l / 2 + 0.01, -w / 2, w / 2, 0.02, 0.02 + l, m);
  } else if (raw == "telephone" || raw == "speaker") {
    const double s = raw == "telephone" ? U(0.15, 0.22) : U(0.15, 0.3);
    box(s, s * U(0.8, 1.2), raw == "telephone" ? 0.08 : s * U(1.2, 2.5), Mat(Dark(rng_)));
  } else if (raw == "television") {
    const int m = Mat(Dark(rng_));
    const double w = U(0.8, 1.3), h = w * 0.58;
    p.Box(-0.12, 0.12, -0.2, 0.2, 0, 0.02, m);
    p.Box(-0.04, 0.0, -0.04, 0.04, 0.02, 0.12, m);
    p.Box(-0.04, 0.02, -w / 2, w / 2, 0.1, 0.1 + h, m);
  } else if (raw == "stool") {
    const int m = Mat(B(0.5) ? Wood(rng_) : Metal(rng_));
    const double s = U(0.3, 0.4), h = B(0.5) ? U(0.42, 0.5) : U(0.6, 0.78);
    for (int i = 0; i < 4; ++i) {
      const double x = (i & 1) ? s / 2 - 0.03 : -s / 2, y = (i & 2) ? s / 2 - 0.03 : -s / 2;
      p.Box(x, x + 0.03, y, y + 0.03, 0, h - 0.04, m);
    }
    p.Box(-s / 2, s / 2, -s / 2, s / 2, h - 0.04, h, m);
  } else if (raw == "ottoman") {
    box(U(0.4, 0.7), U(0.4, 0.9), U(0.35, 0.45), Mat(B(0.6) ? Fabric(rng_) : Leather(rng_)));
  } else if (raw == "clothes") {
    box(U(0.25, 0.5), U(0.25, 0.6), U(0.05, 0.2), Mat(Fabric(rng_)));
  } else if (raw == "toilet paper") {
    box(0.11, 0.11, 0.1, Mat(Flat(rng_, Lin(0.95f, 0.95f, 0.93f))));
  } else if (raw == "computer") {
    box(U(0.4, 0.5), U(0.18, 0.22), U(0.38, 0.48), Mat(B(0.7) ? Dark(rng_) : Laminate(rng_)));
  } else if (raw == "faucet") {
    const int m = Mat(Metal(rng_));
    const double h = U(0.15, 0.3), reach = U(0.12, 0.2);
    p.Box(-0.02, 0.02, -0.02, 0.02, 0, h, m);
    p.Box(-0.02, reach, -0.015, 0.015, h - 0.03, h, m);
  } else if (raw == "rug" || raw == "floor mat") {
    const bool mat = raw == "floor mat";
    SynthMaterial m = Fabric(rng_, 0.2, 0.8);
    m.texture = B(0.5) ? SynthTexture::kNoise : SynthTexture::kTiles;
    m.scale_m = static_cast<float>(mat ? 0.05 : U(0.1, 0.4));
    box(mat ? U(0.5, 0.8) : U(1.2, 2.4), mat ? U(0.4, 0.6) : U(1.6, 3.0), 0.008, Mat(m));
  } else if (raw == "shower curtain") {
    SynthMaterial m = Fabric(rng_, 0.6, 0.95);
    m.texture = SynthTexture::kFolds;
    m.scale_m = 0.12f;
    box(0.03, 1.4, 1.8, Mat(m));
  } else {  // unknown clutter name: a plain box keeps it harmless
    box(0.2, 0.2, 0.2, Mat(Laminate(rng_)));
  }
  p.Finish();
  return p;
}

// ---------------------------------------------------------------------------------------------
// Placement steps.

void SceneBuilder::PlaceRugs() {
  double p = 0;
  std::string raw = "rug";
  switch (style_) {
    case Style::kLiving: p = 0.5; break;
    case Style::kBedroom: p = 0.35; break;
    case Style::kDining: case Style::kOffice: p = 0.2; break;
    case Style::kBathroom: p = 0.5, raw = "floor mat"; break;
    case Style::kKitchen: p = 0.15, raw = "floor mat"; break;
    default: p = 0.1; break;
  }
  if (!B(p)) return;
  const Proto r = MakeClutter(raw, false);
  TryPlace(r, Layer::kRug, 20, [&](int) { return FreeCandidate(r.size, 0.7); });
}

void SceneBuilder::PlaceMantels() {
  while (Consume("mantel")) {
    const Proto p = MakeMantel();
    TryPlace(p, Layer::kClass, 40, [&](int) { return WallCandidate(p.size, 0.005, 0, 0.0); });
  }
}

void SceneBuilder::PlaceBathtubs() {
  while (Consume("bathtub")) {
    const Proto p = MakeBathtub();
    const int obj = TryPlace(p, Layer::kClass, 40,
                             [&](int) { return WallCandidate(p.size, 0.01, 0, 0.8); });
    if (obj < 0 || !B(0.5)) continue;
    // A shower curtain along the open side, hanging from a rod above the rim.
    const SynthObject& tub = s_.objects[obj];
    Proto c = MakeClutter("shower curtain", false);
    c.boxes.front().hi.y() = c.boxes.front().lo.y() + std::min(tub.size.y(), c.size.y());
    c.Finish();
    const double z = std::min(s_.height - c.size.z() - 0.05, tub.size.z() + U(0.1, 0.3));
    const Vector3d f = tub.centre + Heading(tub.yaw) * (tub.size.x() / 2 + 0.02 + c.size.x() / 2);
    const Pose pose{f.x(), f.y(), z, tub.yaw};
    if (Fits(c, pose, Layer::kClutter, true)) Commit(c, pose, Layer::kClutter);
  }
}

void SceneBuilder::PlaceCounterRuns() {
  const bool kitchen = style_ != Style::kBathroom;
  while (Consume("counter")) {
    const double depth = kitchen ? U(0.6, 0.66) : U(0.48, 0.56);
    const double height = kitchen ? U(0.86, 0.93) : U(0.8, 0.87);
    double len = kitchen ? U(1.2, 3.8) : U(0.9, 1.6);
    bool done = false;
    for (int a = 0; a < 40 && !done; ++a) {
      if (a > 0 && a % 8 == 0) len *= 0.8;
      const int w = static_cast<int>(rng_.UniformInt(4));
      const double L = std::min(len, walls_[w].length - 0.04);
      if (L < 0.6) continue;
      const double corner = B(0.5);
      const double s0 = corner ? (B(0.5) ? 0.02 : walls_[w].length - 0.02 - L)
                               : U(0.02, walls_[w].length - 0.02 - L);
      Proto env;
      env.raw = "counter";
      env.Box(0, depth, 0, L, 0, height, 0);
      env.Finish();
      const Pose pose = AgainstWall(w, s0 + L / 2, depth, 0.02, 0);
      if (!Fits(env, pose, Layer::kClass, true)) continue;
      if (!InView(ToWorld(pose, Vector3d(0, 0, height / 2))) && !B(cfg_.out_of_view_keep_prob()))
        continue;
      done = BuildRun(w, s0, L, depth, height, kitchen);
    }
    if (!done) break;
  }
}

bool SceneBuilder::BuildRun(int w, double s0, double len, double depth, double height, bool kitchen) {
  struct Module {
    int type;  // 0 cabinet, 1 sink, 2 oven
    double width;
  };
  std::vector<Module> mods;
  bool sink = Consume("sink");
  std::string oven_raw;
  if (kitchen && len > 1.5) {
    if (Consume("oven")) {
      oven_raw = "oven";
    } else if (Consume("stove")) {
      oven_raw = "stove";
    }
  }
  double sink_w = sink ? (kitchen ? U(0.6, 0.85) : U(0.48, 0.6)) : 0.0;
  double oven_w = oven_raw.empty() ? 0.0 : (B(0.6) ? 0.6 : 0.76);
  if (!oven_raw.empty() && sink_w + oven_w > len - 0.3) {
    Refund(oven_raw);
    oven_raw.clear();
    oven_w = 0;
  }
  if (sink && sink_w > len - 0.3) {
    Refund("sink");
    sink = false;
    sink_w = 0;
  }
  double rest = len - sink_w - oven_w;
  std::vector<double> cab_widths;
  static const double kWidths[] = {0.3, 0.45, 0.6, 0.6, 0.8, 0.9};
  while (rest > 0.25) {
    double wdt = kWidths[rng_.UniformInt(6)];
    if (wdt > rest || rest - wdt < 0.25) wdt = rest;
    cab_widths.push_back(wdt);
    rest -= wdt;
  }
  if (!cab_widths.empty()) cab_widths.back() += rest;
  for (double c : cab_widths) mods.push_back({0, c});
  auto insert_at = [&](Module m) {
    const size_t pos = kitchen ? rng_.UniformInt(mods.size() + 1) : mods.size() / 2;
    mods.insert(mods.begin() + static_cast<long>(pos), m);
  };
  if (sink) insert_at({1, sink_w});
  if (!oven_raw.empty()) insert_at({2, oven_w});
  const int cab_mat = CabinetMaterial();
  const int k = kitchen ? PickWeighted(rng_, {0.45, 0.3, 0.25}) : PickWeighted(rng_, {0.6, 0.3, 0.1});
  const int top_mat = k == 0 ? Mat(Stone(rng_)) : k == 1 ? Mat(Laminate(rng_)) : Mat(Wood(rng_));
  const int sink_mat = kitchen && B(0.7) ? Mat(Stainless(rng_)) : Mat(Porcelain(rng_));
  const double tt = U(0.03, 0.05), gap = 0.02, cab_d = depth - 0.025;
  double s = s0;
  double seg_start = -1;
  auto close_segment = [&](double seg_end) {
    if (seg_start < 0 || seg_end - seg_start < 0.1) {
      seg_start = -1;
      return;
    }
    Proto top;
    top.raw = "counter";
    top.Box(0, depth, 0, seg_end - seg_start, 0, tt, top_mat);
    top.Support(0, depth, 0, seg_end - seg_start, tt, kTop | kCounterTop);
    top.Finish();
    const Pose pose = AgainstWall(w, (seg_start + seg_end) / 2, depth, gap, height - tt);
    if (Fits(top, pose, Layer::kClass, true)) Commit(top, pose, Layer::kClass);
    seg_start = -1;
  };
  for (const Module& m : mods) {
    const double sc = s + m.width / 2;
    if (m.type == 0) {
      const Proto c = MakeCabinet(0, m.width - 0.004, cab_d, height - tt, cab_mat);
      const Pose pose = AgainstWall(w, sc, c.size.x(), gap, 0);
      if (Fits(c, pose, Layer::kClass, true)) Commit(c, pose, Layer::kClass);
      if (seg_start < 0) seg_start = s;
    } else if (m.type == 1) {
      close_segment(s);
      const double bd = U(0.15, 0.2);
      Proto sp;
      sp.raw = "sink";
      const double W = m.width, f = U(0.05, 0.08), b = U(0.08, 0.12), side = 0.04, t = 0.012;
      const double zt = height, zb = height - tt - bd;
      sp.Box(depth - f, depth, -W / 2, W / 2, height - tt, zt, top_mat);    // front rim
      sp.Box(0, b, -W / 2, W / 2, height - tt, zt, top_mat);                // back rim
      sp.Box(b, depth - f, -W / 2, -W / 2 + side, height - tt, zt, top_mat);
      sp.Box(b, depth - f, W / 2 - side, W / 2, height - tt, zt, top_mat);
      sp.Box(b, depth - f, -W / 2 + side, W / 2 - side, zb, zb + t, sink_mat);  // basin
      sp.Box(b, b + t, -W / 2 + side, W / 2 - side, zb, height - tt, sink_mat);
      sp.Box(depth - f - t, depth - f, -W / 2 + side, W / 2 - side, zb, height - tt, sink_mat);
      sp.Box(b, depth - f, -W / 2 + side, -W / 2 + side + t, zb, height - tt, sink_mat);
      sp.Box(b, depth - f, W / 2 - side - t, W / 2 - side, zb, height - tt, sink_mat);
      sp.Finish();
      const Pose pose = AgainstWall(w, sc, depth, gap, zb);
      if (Fits(sp, pose, Layer::kClass, true)) {
        Commit(sp, pose, Layer::kClass);
        Proto faucet = MakeClutter("faucet", true);
        const Vector3d fp = ToWorld(pose, Vector3d(-depth / 2 + b / 2, 0, 0));
        const Pose fpose{fp.x(), fp.y(), height, pose.yaw};
        if (Fits(faucet, fpose, Layer::kClutter, true)) Commit(faucet, fpose, Layer::kClutter);
      } else {
        Refund("sink");
      }
      const Proto c = MakeCabinet(0, m.width - 0.004, cab_d, zb, cab_mat);
      const Pose cpose = AgainstWall(w, sc, c.size.x(), gap, 0);
      if (Fits(c, cpose, Layer::kClass, true)) Commit(c, cpose, Layer::kClass);
    } else {
      close_segment(s);
      const Proto o = MakeOven(oven_raw, m.width - 0.004, depth - 0.01, height);
      const Pose pose = AgainstWall(w, sc, o.size.x(), gap, 0);
      if (Fits(o, pose, Layer::kClass, true)) {
        Commit(o, pose, Layer::kClass);
      } else {
        Refund(oven_raw);
      }
    }
    s += m.width;
  }
  close_segment(s);
  // Upper cabinets over kitchen runs; the collision test keeps them off windows.
  if (kitchen && B(0.7)) {
    const double z0 = U(1.42, 1.56), top = std::min(z0 + U(0.6, 0.85), s_.height - 0.03);
    const double d = U(0.3, 0.36);
    double u = s0;
    while (top - z0 > 0.3 && u < s0 + len - 0.3) {
      double wdt = std::min(s0 + len - u, static_cast<double>(kWidths[2 + rng_.UniformInt(4)]));
      const Proto c = MakeCabinet(2, wdt - 0.004, d, top - z0, cab_mat);
      const Pose pose = AgainstWall(w, u + wdt / 2, c.size.x(), gap, z0);
      if (Fits(c, pose, Layer::kClass, true)) Commit(c, pose, Layer::kClass);
      u += wdt;
    }
  }
  // A refrigerator at one end of a kitchen run.
  if (kitchen && Consume("refridgerator")) {
    const Proto f = MakeRefrigerator();
    bool placed = false;
    for (int side = 0; side < 2 && !placed; ++side) {
      const bool start = (side == 0) == B(0.5);
      const double sc = start ? s0 - 0.03 - f.size.y() / 2 : s0 + len + 0.03 + f.size.y() / 2;
      const Pose pose = AgainstWall(w, sc, f.size.x(), gap, 0);
      if (sc - f.size.y() / 2 < 0 || sc + f.size.y() / 2 > walls_[w].length) continue;
      if (Fits(f, pose, Layer::kClass, true)) {
        Commit(f, pose, Layer::kClass);
        placed = true;
      }
    }
    if (!placed) Refund("refridgerator");
  }
  return true;
}

void SceneBuilder::PlaceBeds() {
  while (Consume("bed")) {
    const Proto bed = MakeBed();
    const bool with_headboard = Consume("headboard");
    const Proto hb = with_headboard ? MakeHeadboard(bed.size.y()) : Proto();
    const double hb_t = with_headboard ? hb.size.x() : 0.0;
    std::optional<Pose> chosen;
    int wall = 0;
    double s_chosen = 0;
    for (int a = 0; a < 40 && !chosen; ++a) {
      const int w = static_cast<int>(rng_.UniformInt(4));
      const double width = std::max(bed.size.y(), hb_t > 0 ? hb.size.y() : 0.0);
      if (walls_[w].length < width + 0.1) continue;
      const double s = B(0.3) ? (B(0.5) ? width / 2 + 0.03 : walls_[w].length - width / 2 - 0.03)
                              : U(width / 2 + 0.03, walls_[w].length - width / 2 - 0.03);
      const Pose pose = AgainstWall(w, s, bed.size.x(), 0.02 + hb_t, 0);
      if (!Fits(bed, pose, Layer::kClass, true)) continue;
      if (with_headboard && !Fits(hb, AgainstWall(w, s, hb_t, 0.02, 0), Layer::kClass, true)) continue;
      if (!InView(ToWorld(pose, Vector3d(0, 0, 0.3))) && !B(cfg_.out_of_view_keep_prob())) continue;
      chosen = pose;
      wall = w;
      s_chosen = s;
    }
    if (!chosen) {
      if (with_headboard) Refund("headboard");
      continue;
    }
    const int obj = Commit(bed, *chosen, Layer::kClass);
    if (with_headboard) Commit(hb, AgainstWall(wall, s_chosen, hb_t, 0.02, 0), Layer::kClass);
    const PlacedInfo info{obj, *chosen, bed.size, wall};
    beds_.push_back(info);
    // Night stands beside the head end.
    for (double side : {-1.0, 1.0}) {
      if (!Consume("night stand")) break;
      const Proto ns = MakeChest("night stand");
      const double off = bed.size.y() / 2 + U(0.03, 0.15) + ns.size.y() / 2;
      const double s = s_chosen + side * off;
      const Pose pose = AgainstWall(wall, s, ns.size.x(), 0.02, 0);
      if (s - ns.size.y() / 2 > 0 && s + ns.size.y() / 2 < walls_[wall].length &&
          Fits(ns, pose, Layer::kClass, true)) {
        Commit(ns, pose, Layer::kClass);
      } else {
        Refund("night stand");
      }
    }
    AddPillows(info, true);
  }
}

void SceneBuilder::AddPillows(const PlacedInfo& host, bool bed) {
  const int n = bed ? static_cast<int>(rng_.UniformInt(4)) : static_cast<int>(rng_.UniformInt(3));
  for (int i = 0; i < n; ++i) {
    const Proto p = MakeClutter("pillow", true);
    // Only the host's own supports.
    std::vector<Support> saved;
    saved.swap(supports_);
    for (const Support& s : saved)
      if (s.object == host.object) supports_.push_back(s);
    // Against the head end or the sofa's back.
    TryPlace(p, Layer::kClutter, 10,
             [&](int) { return SupportCandidate(p.size, bed ? kBedTop : kSeat, 1.0, false); });
    supports_.swap(saved);
  }
}

void SceneBuilder::PlaceSofas() {
  while (Consume("sofa")) {
    const Proto p = MakeSofa();
    int obj = -1;
    int wall = -1;
    if (style_ != Style::kLiving || B(0.7) || sofas_.empty()) {
      for (int a = 0; a < 40 && obj < 0; ++a) {
        const int w = static_cast<int>(rng_.UniformInt(4));
        auto pose = WallCandidate(p.size, 0.03, 0, 0.2, w);
        if (!pose || !Fits(p, *pose, Layer::kClass, true)) continue;
        if (!InView(ToWorld(*pose, Vector3d(0, 0, 0.4))) && !B(cfg_.out_of_view_keep_prob())) continue;
        obj = Commit(p, *pose, Layer::kClass);
        wall = w;
        sofas_.push_back({obj, *pose, p.size, wall});
      }
    }
    if (obj < 0) {
      // Free-standing, facing the room's centre.
      obj = TryPlace(p, Layer::kClass, 40, [&](int) -> std::optional<Pose> {
        auto pose = FreeCandidate(p.size, 0.3);
        if (!pose) return pose;
        const double to_centre = std::atan2(s_.depth / 2 - pose->y, s_.width / 2 - pose->x);
        pose->yaw = std::round(to_centre / (kPi / 2)) * (kPi / 2) + rng_.Normal() * 4 * kDeg;
        return pose;
      });
      if (obj < 0) continue;
      const SynthObject& o = s_.objects[obj];
      sofas_.push_back({obj, {o.centre.x(), o.centre.y(), 0, o.yaw}, p.size, -1});
    }
    AddPillows(sofas_.back(), false);
  }
}

void SceneBuilder::PlaceToilets() {
  while (Consume("toilet")) {
    const Proto p = MakeToilet();
    const int obj = TryPlace(p, Layer::kClass, 40, [&](int) {
      auto pose = WallCandidate(p.size, 0.02, 0, 0.0);
      return pose;
    });
    if (obj >= 0 && B(0.5)) {
      const Proto tp = MakeClutter("toilet paper", true);
      TryPlace(tp, Layer::kClutter, 10,
               [&](int) { return SupportCandidate(tp.size, kTop, 0.5, true, 1.0); });
    }
  }
}

void SceneBuilder::PlaceStandaloneSinks() {
  while (Consume("sink")) {
    const Proto p = MakePedestalSink();
    const int obj = TryPlace(p, Layer::kClass, 40, [&](int) { return WallCandidate(p.size, 0.01, 0, 0.0); });
    if (obj < 0) continue;
    const SynthObject& o = s_.objects[obj];
    Proto f = MakeClutter("faucet", true);
    const Vector3d fp = o.centre - Heading(o.yaw) * (o.size.x() / 2 - 0.04);
    const Pose pose{fp.x(), fp.y(), o.centre.z() + o.size.z() / 2, o.yaw};
    if (Fits(f, pose, Layer::kClutter, true)) Commit(f, pose, Layer::kClutter);
  }
}

void SceneBuilder::PlaceRefrigerators() {
  while (Consume("refridgerator")) {
    const Proto p = MakeRefrigerator();
    TryPlace(p, Layer::kClass, 40, [&](int) { return WallCandidate(p.size, 0.03, 0, 0.6); });
  }
}

void SceneBuilder::PlaceOvens() {
  for (const char* raw : {"oven", "stove"})
    while (Consume(raw)) {
      const Proto p = MakeOven(raw, 0, 0, 0);
      TryPlace(p, Layer::kClass, 40, [&](int) { return WallCandidate(p.size, 0.02, 0, 0.3); });
    }
}

void SceneBuilder::PlaceWallStorage() {
  for (const char* raw : {"bookshelf", "shelves"}) {
    while (Consume(raw)) {
      const Proto p = MakeShelf(raw);
      int obj;
      if (style_ == Style::kStore && B(0.5)) {
        obj = TryPlace(p, Layer::kClass, 40, [&](int) -> std::optional<Pose> {
          auto pose = FreeCandidate(p.size, 0.0);
          if (pose) pose->yaw = static_cast<double>(rng_.UniformInt(4)) * kPi / 2;
          return pose;
        });
      } else {
        obj = TryPlace(p, Layer::kClass, 40, [&](int) { return WallCandidate(p.size, 0.02, 0, 0.3); });
      }
      if (obj >= 0) shelves_.push_back({obj, {}, p.size, -1});
    }
  }
  while (Consume("cabinet")) {
    int variant;
    switch (style_) {
      case Style::kKitchen: variant = PickWeighted(rng_, {0.4, 0.3, 0.3, 0, 0}); break;
      case Style::kOffice: case Style::kClassroom:
        variant = PickWeighted(rng_, {0.3, 0.2, 0.05, 0.45, 0}); break;
      case Style::kBathroom: variant = PickWeighted(rng_, {0.5, 0.2, 0.3, 0, 0}); break;
      case Style::kLiving: case Style::kDining: variant = PickWeighted(rng_, {0.2, 0.2, 0.05, 0, 0.55}); break;
      case Style::kBedroom: variant = PickWeighted(rng_, {0.2, 0.6, 0.05, 0.05, 0.1}); break;
      default: variant = PickWeighted(rng_, {0.3, 0.3, 0.1, 0.15, 0.15}); break;
    }
    const Proto p = MakeCabinet(variant);
    const double z = variant == 2 ? std::min(U(1.4, 1.6), s_.height - p.size.z() - 0.05) : 0.0;
    TryPlace(p, Layer::kClass, 40, [&](int) { return WallCandidate(p.size, 0.02, z, 0.3); });
  }
  for (const char* raw : {"dresser", "chest", "night stand"}) {
    while (Consume(raw)) {
      const Proto p = MakeChest(raw);
      // Night stands left without a bed still stand by something: a wall.
      TryPlace(p, Layer::kClass, 40, [&](int) { return WallCandidate(p.size, 0.02, 0, 0.3); });
    }
  }
}

int SceneBuilder::PlaceChairFacing(const PlacedInfo& target, double side_yaw, double lateral,
                                   int variant) {
  // The chair stands on the side of `target` at heading `side_yaw` (room frame) and faces it.
  const Proto c = MakeChair(variant);
  const double cs = std::cos(side_yaw - target.pose.yaw), sn = std::sin(side_yaw - target.pose.yaw);
  const double half = std::abs(cs) * target.size.x() / 2 + std::abs(sn) * target.size.y() / 2;
  const double dist = half + U(0.02, 0.3) + c.size.x() / 2;
  const Vector2d dir(std::cos(side_yaw), std::sin(side_yaw));
  const Vector2d lat(-dir.y(), dir.x());
  const Vector2d p = Vector2d(target.pose.x, target.pose.y) + dir * dist + lat * lateral;
  const Pose pose{p.x(), p.y(), 0, side_yaw + kPi + rng_.Normal() * 8 * kDeg};
  if (!Consume("chair")) return -1;
  if (!Fits(c, pose, Layer::kClass, true)) {
    Refund("chair");
    return -1;
  }
  return Commit(c, pose, Layer::kClass);
}

void SceneBuilder::PlaceDesks() {
  const bool office = style_ == Style::kOffice || style_ == Style::kClassroom;
  if (style_ == Style::kClassroom) {
    // Rows facing the wall in front of the camera, where the board goes.
    const int front = (camera_wall_ + 2) % 4;
    const Wall& fw = walls_[front];
    const double row_gap = U(1.1, 1.5), col_gap = U(0.15, 0.6);
    const Proto proto = MakeTable("desk", 3);
    const int cols = std::max(1, static_cast<int>((fw.length - 0.6) / (proto.size.y() + col_gap)));
    const double extent = (front % 2 == 0) ? s_.depth : s_.width;
    double dist = U(1.2, 2.0);
    while (Count("desk") > 0 && dist < extent - 0.8) {
      for (int c = 0; c < cols && Count("desk") > 0; ++c) {
        const double s = 0.3 + (c + 0.5) * (fw.length - 0.6) / cols;
        const Proto d = MakeTable("desk", 3);
        const Vector2d p = WallPoint(front, s) + fw.n * dist;
        const Pose pose{p.x(), p.y(), 0, fw.yaw + rng_.Normal() * 3 * kDeg};
        if (!Fits(d, pose, Layer::kClass, true)) continue;
        Consume("desk");
        const int obj = Commit(d, pose, Layer::kClass);
        desks_.push_back({obj, pose, d.size, -1});
        PlaceChairFacing(desks_.back(), pose.yaw, U(-0.1, 0.1), 0);
      }
      dist += row_gap;
    }
  }
  while (Consume("desk")) {
    const Proto d = MakeTable("desk", 3);
    int obj = -1;
    int wall = -1;
    Pose pose;
    if (B(0.8)) {
      for (int a = 0; a < 40 && obj < 0; ++a) {
        const int w = static_cast<int>(rng_.UniformInt(4));
        auto cand = WallCandidate(d.size, 0.02, 0, 0.3, w);
        if (!cand || !Fits(d, *cand, Layer::kClass, true)) continue;
        if (!InView(ToWorld(*cand, Vector3d(0, 0, 0.4))) && !B(cfg_.out_of_view_keep_prob())) continue;
        pose = *cand;
        wall = w;
        obj = Commit(d, pose, Layer::kClass);
      }
    }
    if (obj < 0) {
      obj = TryPlace(d, Layer::kClass, 40, [&](int) { return FreeCandidate(d.size, 0.3); });
      if (obj < 0) continue;
      const SynthObject& o = s_.objects[obj];
      pose = {o.centre.x(), o.centre.y(), 0, o.yaw};
    }
    desks_.push_back({obj, pose, d.size, wall});
    if (B(office ? 0.9 : 0.7)) PlaceChairFacing(desks_.back(), pose.yaw, U(-0.2, 0.2), office ? 1 : -1);
  }
}

void SceneBuilder::PlaceTables() {
  const bool side_tables = style_ == Style::kLiving || style_ == Style::kBedroom;
  while (Consume("table")) {
    const Proto t = MakeTable("table", side_tables && B(0.7) ? 2 : 0);
    const bool small = t.size.y() < 0.8;
    const int obj = TryPlace(t, Layer::kClass, 40, [&](int) {
      if (small && B(0.5)) return WallCandidate(t.size, 0.02, 0, 0.3);
      return FreeCandidate(t.size, small ? 0.2 : 0.8);
    });
    if (obj < 0) continue;
    const SynthObject& o = s_.objects[obj];
    const PlacedInfo info{obj, {o.centre.x(), o.centre.y(), 0, o.yaw}, t.size, -1};
    tables_.push_back(info);
    if (small) continue;
    // Chairs around: along both long sides, then the ends.
    // (Not through `o`: placing a chair grows s_.objects, which may move it.)
    const double slot = U(0.55, 0.75);
    for (int side = 0; side < 4; ++side) {
      const double yaw = info.pose.yaw + side * kPi / 2;
      const double edge = (side % 2 == 0) ? t.size.y() : t.size.x();
      const int n = std::max(side % 2 == 0 ? 0 : 1, static_cast<int>(edge / slot));
      for (int i = 0; i < n; ++i) {
        if (Count("chair") <= 0 || !B(0.85)) continue;
        const double lateral = (i + 0.5) * edge / n - edge / 2;
        PlaceChairFacing(info, yaw, lateral, 0);
      }
    }
  }
}

void SceneBuilder::PlaceCoffeeTables() {
  size_t next_sofa = 0;
  while (Consume("coffee table")) {
    const Proto t = MakeTable("coffee table", 1);
    int obj = -1;
    while (obj < 0 && next_sofa < sofas_.size()) {
      const PlacedInfo& sofa = sofas_[next_sofa++];
      for (int a = 0; a < 6 && obj < 0; ++a) {
        const double d = sofa.size.x() / 2 + U(0.3, 0.55) + t.size.x() / 2;
        const Vector3d p = Vector3d(sofa.pose.x, sofa.pose.y, 0) + Heading(sofa.pose.yaw) * d;
        const Pose pose{p.x(), p.y(), 0, sofa.pose.yaw + rng_.Normal() * 3 * kDeg};
        if (Fits(t, pose, Layer::kClass, true)) obj = Commit(t, pose, Layer::kClass);
      }
    }
    if (obj < 0) obj = TryPlace(t, Layer::kClass, 40, [&](int) { return FreeCandidate(t.size, 0.6); });
    if (obj < 0) continue;
    const SynthObject& o = s_.objects[obj];
    coffee_tables_.push_back({obj, {o.centre.x(), o.centre.y(), 0, o.yaw}, t.size, -1});
  }
}

void SceneBuilder::PlaceChairs() {
  int guard = 0;
  while (Count("chair") > 0 && guard++ < 60) {
    const int mode = PickWeighted(rng_, {style_ == Style::kLiving ? 0.6 : 0.05,
                                         tables_.empty() && desks_.empty() ? 0.0 : 0.45, 0.3, 0.2});
    if (mode == 0 && !coffee_tables_.empty()) {  // armchairs around a coffee table
      const PlacedInfo& t = coffee_tables_[rng_.UniformInt(coffee_tables_.size())];
      const double side = t.pose.yaw + (B(0.5) ? kPi / 2 : -kPi / 2) + (B(0.3) ? kPi / 2 : 0);
      PlaceChairFacing(t, side, U(-0.2, 0.2), 2);
      continue;
    }
    if (mode == 1 && (!tables_.empty() || !desks_.empty())) {
      const bool desk = tables_.empty() || (!desks_.empty() && B(0.5));
      const PlacedInfo& t = desk ? desks_[rng_.UniformInt(desks_.size())]
                                 : tables_[rng_.UniformInt(tables_.size())];
      const double side = t.pose.yaw + static_cast<double>(rng_.UniformInt(4)) * kPi / 2;
      PlaceChairFacing(t, side, U(-0.3, 0.3), desk && style_ == Style::kOffice ? 1 : -1);
      continue;
    }
    const int variant = style_ == Style::kLiving ? 2 : style_ == Style::kOffice ? 1 : -1;
    const Proto c = MakeChair(variant);
    Consume("chair");
    int obj;
    if (mode == 2) {
      obj = TryPlace(c, Layer::kClass, 30, [&](int) { return WallCandidate(c.size, 0.03, 0, 0.2); });
    } else {
      obj = TryPlace(c, Layer::kClass, 30, [&](int) -> std::optional<Pose> {
        auto pose = FreeCandidate(c.size, 0.2);
        if (pose) pose->yaw = U(-kPi, kPi);
        return pose;
      });
    }
    (void)obj;
  }
}

void SceneBuilder::PlaceBoards() {
  bool first = true;
  for (const char* raw : {"whiteboard", "blackboard", "board"}) {
    while (Consume(raw)) {
      const bool large = style_ == Style::kClassroom && first;
      const Proto p = MakeBoard(raw, large);
      const double z = U(0.8, 1.05);
      if (p.size.z() + z > s_.height - 0.05) continue;
      const int front = (camera_wall_ + 2) % 4;
      TryPlace(p, Layer::kClass, 40, [&](int a) {
        return WallCandidate(p.size, 0.0, z, 0.0, large && a < 20 ? front : -1);
      });
      first = false;
    }
  }
}

// A keyboard in front of a monitor standing at `pose`.
void SceneBuilder::AddKeyboard(const Pose& pose, const Vector3d& size) {
  if (!B(0.7)) return;
  const Proto k = MakeClutter("keyboard", true);
  const Vector3d p = Vector3d(pose.x, pose.y, 0) + Heading(pose.yaw) * (size.x() / 2 + U(0.05, 0.2) + k.size.x() / 2);
  const Pose kp{p.x(), p.y(), pose.z, pose.yaw + rng_.Normal() * 4 * kDeg};
  if (Fits(k, kp, Layer::kClutter, true)) Commit(k, kp, Layer::kClutter);
}

void SceneBuilder::PlaceOnSupports(const std::string& raw, int kinds, double back_bias) {
  while (Consume(raw)) {
    const Proto p = raw == "monitor" ? MakeMonitor() : raw == "printer" ? MakePrinter() : MakeMicrowave();
    int obj = -1;
    // Preferred supports first, then any table-like top below 1.3 m.
    for (int pass = 0; pass < 2 && obj < 0; ++pass) {
      const int k = pass == 0 ? kinds : (kTop | kDeskTop | kCounterTop);
      obj = TryPlace(p, Layer::kClass, 30,
                     [&](int) { return SupportCandidate(p.size, k, back_bias, false, 1.3); });
    }
    if (obj >= 0 && raw == "monitor") {
      const SynthObject& o = s_.objects[obj];
      AddKeyboard({o.centre.x(), o.centre.y(), o.centre.z() - o.size.z() / 2, o.yaw}, o.size);
    }
  }
}

void SceneBuilder::FillShelves() {
  const double p_fill = style_ == Style::kStore ? 0.9 : 0.55;
  const size_t n = supports_.size();
  for (size_t i = 0; i < n; ++i) {
    const Support sp = supports_[i];
    if (!(sp.kind & kShelfBoard) || !B(p_fill)) continue;
    // The next board up bounds the books' height; the collision test enforces it.
    const double len = 2 * sp.h.y() * U(0.3, 1.0);
    const Proto row = MakeBooksRow(len - 0.01, 2 * sp.h.x() - 0.01, 0.26);
    const double ly = U(-(sp.h.y() - len / 2), sp.h.y() - len / 2);
    const double lx = -sp.h.x() + row.size.x() / 2 + 0.003;
    const double cs = std::cos(sp.yaw), sn = std::sin(sp.yaw);
    for (double shrink : {1.0, 0.8, 0.6}) {
      Proto r = row;
      for (LocalBox& b : r.boxes) b.hi.z() = b.lo.z() + (b.hi.z() - b.lo.z()) * shrink;
      r.Finish();
      const Pose pose{sp.c.x() + cs * lx - sn * ly, sp.c.y() + sn * lx + cs * ly, sp.z, sp.yaw};
      if (Fits(r, pose, Layer::kClutter, true)) {
        Commit(r, pose, Layer::kClutter);
        break;
      }
    }
  }
}

void SceneBuilder::PlaceOneClutter(const std::string& raw) {
  // Where each kind of clutter goes.
  if (raw == "pillow") {
    std::vector<PlacedInfo> hosts = beds_;
    hosts.insert(hosts.end(), sofas_.begin(), sofas_.end());
    if (hosts.empty()) return;
    const size_t i = rng_.UniformInt(hosts.size());
    const PlacedInfo h = hosts[i];
    std::vector<Support> saved;
    saved.swap(supports_);
    for (const Support& s : saved)
      if (s.object == h.object) supports_.push_back(s);
    const Proto p = MakeClutter(raw, true);
    TryPlace(p, Layer::kClutter, 10, [&](int) { return SupportCandidate(p.size, kBedTop | kSeat, 0.8, false); });
    supports_.swap(saved);
    return;
  }
  const bool wall_item = raw == "picture" || raw == "clock" || raw == "mirror" ||
                         (raw == "towel" && B(0.7)) || (raw == "television" && B(0.3));
  if (wall_item) {
    const Proto p = MakeClutter(raw, true);
    double z = raw == "mirror" ? U(1.0, 1.3) : raw == "towel" ? U(0.8, 1.2) : U(1.1, 1.8);
    z = std::min(z, s_.height - p.size.z() - 0.05);
    if (z < 0.3) return;
    TryPlace(p, Layer::kClutter, 20, [&](int) { return WallCandidate(p.size, 0.0, z, 0.0); });
    return;
  }
  const bool floor_only = raw == "bag" || raw == "basket" || raw == "garbage bin" ||
                          raw == "stool" || raw == "ottoman" || raw == "computer";
  const bool top_only = raw == "bottle" || raw == "cup" || raw == "bowl" || raw == "paper" ||
                        raw == "keyboard" || raw == "laptop" || raw == "telephone" ||
                        raw == "vase" || raw == "towel" || raw == "television";
  bool on_top = top_only || (!floor_only && B(0.55));
  const Proto p = MakeClutter(raw, on_top);
  if (on_top) {
    int kinds = kTop | kDeskTop | kCounterTop | kShelfBoard;
    if (raw == "clothes") kinds |= kBedTop | kSeat;
    if (raw == "television") kinds = kTop;
    if (TryPlace(p, Layer::kClutter, 15,
                 [&](int) { return SupportCandidate(p.size, kinds, 0.3, true, 1.6); }) >= 0 ||
        top_only)
      return;
  }
  // On the floor, mostly by a wall or by furniture.
  TryPlace(p, Layer::kClutter, 20, [&](int) -> std::optional<Pose> {
    if (B(0.6)) {
      auto pose = WallCandidate(p.size, U(0.02, 0.3), 0, 0.2);
      if (pose) pose->yaw += rng_.Normal() * 15 * kDeg;
      return pose;
    }
    auto pose = FreeCandidate(p.size, 0.0);
    if (pose) pose->yaw = U(-kPi, kPi);
    return pose;
  });
}

void SceneBuilder::PlaceClutter() {
  struct Entry {
    const char* raw;
    double weight;
  };
  std::vector<Entry> palette;
  switch (style_) {
    case Style::kBedroom:
      palette = {{"pillow", 3}, {"clothes", 3}, {"box", 2}, {"bag", 2}, {"lamp", 2}, {"books", 2},
                 {"picture", 3}, {"clock", 0.5}, {"basket", 1}, {"paper", 1}, {"plant", 0.5},
                 {"television", 0.5}, {"garbage bin", 0.5}};
      break;
    case Style::kKitchen:
      palette = {{"bottle", 4}, {"cup", 2}, {"bowl", 2}, {"box", 1.5}, {"plant", 0.5},
                 {"garbage bin", 1}, {"basket", 1}, {"picture", 1}, {"clock", 0.5},
                 {"paper", 1}, {"stool", 1}, {"towel", 0.5}, {"vase", 0.5}};
      break;
    case Style::kLiving:
      palette = {{"pillow", 3}, {"lamp", 2.5}, {"books", 2}, {"picture", 3}, {"plant", 1.5},
                 {"box", 1}, {"vase", 1}, {"television", 1.5}, {"ottoman", 0.5},
                 {"speaker", 0.7}, {"paper", 1}, {"basket", 0.5}, {"clock", 0.3}};
      break;
    case Style::kBathroom:
      palette = {{"towel", 4}, {"bottle", 4}, {"toilet paper", 1.5}, {"mirror", 2}, {"basket", 1},
                 {"garbage bin", 1.5}, {"cup", 1}, {"box", 0.5}, {"picture", 0.5}};
      break;
    case Style::kDining:
      palette = {{"bowl", 2}, {"cup", 2}, {"bottle", 2}, {"vase", 1.5}, {"plant", 1.5},
                 {"picture", 3}, {"paper", 1}, {"lamp", 1}, {"box", 1}, {"clock", 0.5}};
      break;
    case Style::kOffice:
      palette = {{"paper", 4}, {"box", 3}, {"books", 3}, {"computer", 1.5}, {"telephone", 1},
                 {"garbage bin", 1.5}, {"bag", 1.5}, {"picture", 1}, {"plant", 1}, {"laptop", 1},
                 {"cup", 1}, {"lamp", 0.5}, {"clock", 0.3}};
      break;
    case Style::kClassroom:
      palette = {{"paper", 3}, {"books", 3}, {"bag", 3}, {"box", 2}, {"picture", 1.5},
                 {"clock", 0.5}, {"garbage bin", 1}, {"laptop", 0.5}};
      break;
    case Style::kStore:
      palette = {{"books", 6}, {"box", 3}, {"picture", 1}, {"paper", 2}, {"bag", 1}, {"plant", 0.5}};
      break;
    default:
      palette = {{"box", 3}, {"books", 2}, {"paper", 2}, {"picture", 2}, {"bag", 1}, {"lamp", 1},
                 {"plant", 1}, {"bottle", 1}, {"cup", 1}, {"pillow", 1}, {"clothes", 1}};
      break;
  }
  double total = 0;
  for (const Entry& e : palette) total += e.weight;
  const int n = std::min(200, Poisson(rng_, cfg_.clutter_mean() * type_.clutter_scale()));
  for (int i = 0; i < n; ++i) {
    double u = rng_.Uniform() * total;
    const char* raw = palette.back().raw;
    for (const Entry& e : palette) {
      if (u < e.weight) {
        raw = e.raw;
        break;
      }
      u -= e.weight;
    }
    PlaceOneClutter(raw);
  }
}

void SceneBuilder::Build() {
  SampleRoom();
  AddShell();
  AddLights();
  PlaceCamera();
  SampleCounts();
  PlaceDoors();
  PlaceRugs();
  // The big pieces first; windows then take the wall space above and between them, which is
  // where real rooms have them.
  PlaceMantels();
  PlaceBathtubs();
  PlaceCounterRuns();
  PlaceBeds();
  PlaceSofas();
  PlaceWindows();
  for (const WindowInfo& w : windows_) {
    DressWindow(w);
    // Daylight, as a soft source just inside the window.
    if (!B(0.5)) continue;
    SynthLight l;
    const Vector2d p = WallPoint(w.wall, w.s) + walls_[w.wall].n * 0.6;
    l.position = Vector3d(p.x(), p.y(), (w.z0 + w.z1) / 2);
    l.intensity = static_cast<float>(U(0.2, 0.5));
    l.colour = Vector3f(0.9f, 0.95f, 1.0f);
    s_.lights.push_back(l);
  }
  // Boards claim wall space before tall furniture does, as classrooms and offices are planned.
  PlaceBoards();
  PlaceToilets();
  PlaceStandaloneSinks();
  PlaceRefrigerators();
  PlaceOvens();
  PlaceWallStorage();
  PlaceDesks();
  PlaceTables();
  PlaceCoffeeTables();
  PlaceChairs();
  PlaceOnSupports("monitor", kDeskTop, 0.9);
  PlaceOnSupports("printer", kDeskTop | kTop, 0.5);
  PlaceOnSupports("microwave", kCounterTop, 0.9);
  FillShelves();
  PlaceClutter();
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public functions.

const std::vector<std::string>& SynthClassNames() {
  static const std::vector<std::string>* names = new std::vector<std::string>{
      "mantel", "counter", "toilet", "sink", "bathtub", "bed", "headboard",
      "table", "shelf", "cabinet", "sofa", "chair", "chest", "refrigerator",
      "oven", "microwave", "blinds", "curtain", "board", "monitor", "printer"};
  return *names;
}

const std::vector<std::string>& SynthLabelNames() { return Labels().names; }

int SynthLabelOf(std::string_view raw_name) {
  const auto& m = Labels().label_of;
  auto it = m.find(raw_name);
  return it == m.end() ? 0 : it->second;
}

int SynthClassOfLabel(int label) {
  const LabelTable& t = Labels();
  if (label < 1 || label > static_cast<int>(t.names.size())) return -1;
  return t.class_of[label - 1];
}

bool SynthIsBuildable(std::string_view raw_name) { return SynthClassOfLabel(SynthLabelOf(raw_name)) >= 0; }

std::string SynthFrameId(int frame_index) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d", frame_index);
  return buf;
}

void SynthScaledIntrinsics(const SynthConfig& config, double* fx, double* fy, double* cx,
                           double* cy) {
  const double sx = config.width() / 640.0, sy = config.height() / 480.0;
  *fx = config.fx() * sx;
  *fy = config.fy() * sy;
  *cx = (config.cx() + 0.5) * sx - 0.5;
  *cy = (config.cy() + 0.5) * sy - 0.5;
}

Status ValidateSynthConfig(const SynthConfig& c) {
  HS_RETURN_IF_ERROR(CheckBounds(c, ""));
  if (c.train_frames() > c.frames())
    return Status::InvalidArgument("synth config: train_frames (" + std::to_string(c.train_frames()) +
                                   ") is above frames (" + std::to_string(c.frames()) + ")");
  HS_RETURN_IF_ERROR(CheckPair(c.room_width_min_m(), c.room_width_max_m(), "room_width_min_m", "room_width_max_m"));
  HS_RETURN_IF_ERROR(CheckPair(c.room_depth_min_m(), c.room_depth_max_m(), "room_depth_min_m", "room_depth_max_m"));
  HS_RETURN_IF_ERROR(CheckPair(c.room_height_min_m(), c.room_height_max_m(), "room_height_min_m", "room_height_max_m"));
  HS_RETURN_IF_ERROR(CheckPair(c.camera_height_min_m(), c.camera_height_max_m(), "camera_height_min_m", "camera_height_max_m"));
  HS_RETURN_IF_ERROR(CheckPair(c.camera_pitch_min_deg(), c.camera_pitch_max_deg(), "camera_pitch_min_deg", "camera_pitch_max_deg"));
  HS_RETURN_IF_ERROR(CheckPair(c.camera_wall_distance_min_m(), c.camera_wall_distance_max_m(), "camera_wall_distance_min_m", "camera_wall_distance_max_m"));
  HS_RETURN_IF_ERROR(CheckPair(c.lights_min(), c.lights_max(), "lights_min", "lights_max"));
  HS_RETURN_IF_ERROR(CheckPair(c.ambient_min(), c.ambient_max(), "ambient_min", "ambient_max"));
  HS_RETURN_IF_ERROR(CheckPair(c.kinect().min_range_m(), c.kinect().max_range_m(), "kinect.min_range_m", "kinect.max_range_m"));
  if (c.camera_height_max_m() > c.room_height_min_m() - 0.1)
    return Status::InvalidArgument("synth config: camera_height_max_m (" + FormatNumber(c.camera_height_max_m()) +
                                   ") must be at least 0.1 below room_height_min_m (" +
                                   FormatNumber(c.room_height_min_m()) + ")");
  if (c.scene_types_size() == 0)
    return Status::InvalidArgument("synth config: scene_types is empty; the table is required");
  double total = 0;
  std::set<std::string> names;
  for (int i = 0; i < c.scene_types_size(); ++i) {
    const SynthSceneType& t = c.scene_types(i);
    const std::string where = "synth config: scene_types[" + std::to_string(i) + "]";
    if (t.name().empty()) return Status::InvalidArgument(where + ".name is empty");
    if (!names.insert(t.name()).second)
      return Status::InvalidArgument(where + ".name '" + t.name() + "' appears twice");
    total += t.frequency();
    std::set<std::string> objects;
    for (int j = 0; j < t.objects_size(); ++j) {
      const std::string& n = t.objects(j).name();
      const std::string ow = where + ".objects[" + std::to_string(j) + "].name";
      if (!SynthIsBuildable(n))
        return Status::InvalidArgument(ow + ": '" + n + "' is not a raw name the generator builds");
      if (!objects.insert(n).second)
        return Status::InvalidArgument(ow + ": '" + n + "' appears twice in scene type '" + t.name() + "'");
    }
  }
  if (!(total > 0))
    return Status::InvalidArgument("synth config: scene_types: every frequency is 0");
  return Status::OK();
}

int ChooseSceneType(const SynthConfig& config, int frame_index) {
  Rng rng = FrameRng(config.seed(), "synth-scene-type", SynthFrameId(frame_index));
  double total = 0;
  for (const SynthSceneType& t : config.scene_types()) total += t.frequency();
  double u = rng.Uniform() * total;
  int last = 0;
  for (int i = 0; i < config.scene_types_size(); ++i) {
    const double f = config.scene_types(i).frequency();
    if (f <= 0) continue;
    last = i;
    if (u < f) return i;
    u -= f;
  }
  return last;
}

StatusOr<SynthScene> BuildScene(const SynthConfig& config, int frame_index) {
  HS_RETURN_IF_ERROR(ValidateSynthConfig(config));
  if (frame_index < 1 || frame_index > config.frames())
    return Status::InvalidArgument("synth: frame index " + std::to_string(frame_index) +
                                   " is outside 1..frames (" + std::to_string(config.frames()) + ")");
  SynthScene scene;
  scene.frame_index = frame_index;
  const SynthSceneType& type = config.scene_types(ChooseSceneType(config, frame_index));
  scene.scene_type = type.name();
  SceneBuilder builder(config, type, FrameRng(config.seed(), "synth-scene", SynthFrameId(frame_index)),
                       &scene);
  builder.Build();
  return scene;
}

double CuboidOverlapVolume(const Vector3d& centre_a, const Vector3d& size_a, double yaw_a,
                           const Vector3d& centre_b, const Vector3d& size_b, double yaw_b) {
  const double z = std::min(centre_a.z() + size_a.z() / 2, centre_b.z() + size_b.z() / 2) -
                   std::max(centre_a.z() - size_a.z() / 2, centre_b.z() - size_b.z() / 2);
  if (z <= 0) return 0;
  const std::vector<Vector2d> clipped =
      ClipPolygon(Footprint(centre_a, size_a, yaw_a), Footprint(centre_b, size_b, yaw_b));
  if (clipped.size() < 3) return 0;
  return PolygonArea(clipped) * z;
}

}  // namespace hs
