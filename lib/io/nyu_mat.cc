// NYU Depth v2 .mat reading and writing (see nyu_mat.h for the layout and the thread-safety
// contract: one process-wide mutex around every matio and HDF5 call made here).
//
// Who does what: matio writes the v7.3 labeled file (Mat_VarWriteAppend) and reads and writes the
// small MAT v5 files. Reading v7.3 goes to HDF5 directly, because matio 1.5.23 finds a v7.3
// variable by rescanning the file from its first variable and building full info for each one on
// the way, cell arrays included, with an H5Iget_name per cell (matio issues #135, #196, #198).
// With NYU's 894 names and 2 x 1449 scene strings that made opening a 1449-frame file take
// 185 s; reading the same layout through HDF5 takes milliseconds. Both paths share one lock, one
// log capture and one error adapter.
#include "lib/io/nyu_mat.h"

#include <hdf5.h>
#include <matio.h>
#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string_view>
#include <system_error>
#include <utility>

namespace hs {
namespace {

constexpr char kImages[] = "images";
constexpr char kDepths[] = "depths";
constexpr char kRawDepths[] = "rawDepths";
constexpr char kLabels[] = "labels";
constexpr char kInstances[] = "instances";
constexpr char kAccelData[] = "accelData";
constexpr char kNames[] = "names";
constexpr char kScenes[] = "scenes";
constexpr char kSceneTypes[] = "sceneTypes";
constexpr char kTrainNdxs[] = "trainNdxs";
constexpr char kTestNdxs[] = "testNdxs";
constexpr size_t kMaxLogLines = 64;
constexpr size_t kMaxDetailChars = 240;
constexpr size_t kMaxNames = 65535;  // labels are uint16
// Sizes read from a file decide allocations, so a corrupt size must fail as a Status rather than
// reach std::vector (which would throw or exhaust memory). The limits are far above NYU's.
constexpr size_t kMaxFramePixels = size_t{1} << 26;  // 8192 x 8192
constexpr size_t kMaxFrames = size_t{1} << 22;
constexpr size_t kMaxCellElements = size_t{1} << 24;
constexpr size_t kMaxStringChars = size_t{1} << 20;
constexpr size_t kMaxVectorElements = size_t{1} << 27;
constexpr size_t kMaxRank = 32;

// ---------------------------------------------------------------------------------------------
// Library lock and log capture.

std::mutex& LibraryMutex() {
  static std::mutex mutex;
  return mutex;
}

std::atomic<MatioLogHook> g_log_hook{nullptr};
// The lines of the MatioCall that holds LibraryMutex, or nullptr; only touched under the mutex.
std::vector<std::string>* g_log_sink = nullptr;

void CollectMatioLog(int level, char* message) {
  if (message == nullptr) return;
  if (MatioLogHook hook = g_log_hook.load()) hook(level, message);
  if (g_log_sink != nullptr && g_log_sink->size() < kMaxLogLines) g_log_sink->emplace_back(message);
}

// Scope of one use of matio or HDF5: holds the process-wide lock and collects what both log
// meanwhile. Mat_LogInitFunc also points HDF5's automatic error reporting (per thread in a
// thread-safe HDF5) at matio's log, so it is installed on every entry: that covers whichever
// thread is calling, and undoes anyone else in the process changing it.
class MatioCall {
 public:
  MatioCall() : lock_(LibraryMutex()) {
    g_log_sink = &lines_;
    Mat_LogInitFunc("holiscene", &CollectMatioLog);
  }
  ~MatioCall() { g_log_sink = nullptr; }
  MatioCall(const MatioCall&) = delete;
  MatioCall& operator=(const MatioCall&) = delete;

  bool logged() const { return !lines_.empty(); }
  size_t log_lines() const { return lines_.size(); }

  // One line from the collected log: matio's own first message, and of an HDF5 error stack the
  // innermost entry ("H5F__super_read(): File has been truncated"), the one that says why.
  std::string Detail() const {
    std::string matio_part, hdf5_part;
    for (const std::string& line : lines_) {
      const size_t minor = line.find("minor: ");
      if (line.find("HDF5") != std::string::npos && minor != std::string::npos) {
        std::string func;
        const size_t in = line.find(" in ");
        const size_t paren = line.find("()", in == std::string::npos ? 0 : in);
        if (in != std::string::npos && paren != std::string::npos) {
          func = line.substr(in + 4, paren + 2 - (in + 4)) + ": ";
        }
        hdf5_part = func + line.substr(minor + 7);
      } else if (matio_part.empty()) {
        matio_part = line;
      }
    }
    std::string out = matio_part;
    if (!hdf5_part.empty()) out += (out.empty() ? "HDF5 " : "; HDF5 ") + hdf5_part;
    for (char& c : out) {
      if (c == '\n' || c == '\r' || c == '\t') c = ' ';
    }
    if (out.size() > kMaxDetailChars) out = out.substr(0, kMaxDetailChars) + "...";
    return out;
  }

 private:
  std::lock_guard<std::mutex> lock_;
  std::vector<std::string> lines_;
};

// ---------------------------------------------------------------------------------------------
// Messages.

// What a message is about: "path: variable 'v', frame 12".
struct Where {
  Where(std::string_view p, std::string_view v = {}, int f = -1) : path(p), variable(v), frame(f) {}
  std::string_view path;
  std::string_view variable;  // empty: the file as a whole
  int frame;                  // 0-based; printed 1-based; -1: no frame
};

std::string Prefix(const Where& where) {
  std::string out(where.path);
  if (!where.variable.empty()) {
    out += ": variable '";
    out += where.variable;
    out += "'";
  }
  if (where.frame >= 0) {
    out += where.variable.empty() ? ": frame " : ", frame ";
    out += std::to_string(where.frame + 1);
  }
  return out;
}

Status Error(StatusCode code, const Where& where, std::string_view what) {
  std::string message = Prefix(where);
  message += ": ";
  message += what;
  return Status(code, std::move(message));
}

// The one adapter from a library failure (a NULL or negative result, a non-zero matio code) to a
// Status: what failed, matio's code if there is one, and why, from the log matio and HDF5 wrote.
Status MatioFailure(StatusCode code, const Where& where, std::string_view what,
                    const MatioCall& call, int rc = 0) {
  std::string text(what);
  const std::string detail = call.Detail();
  if (rc != 0 || !detail.empty()) {
    text += " (matio";
    if (rc != 0) text += " error " + std::to_string(rc);
    if (!detail.empty()) text += ": " + detail;
    text += ")";
  }
  return Error(code, where, text);
}

// ---------------------------------------------------------------------------------------------
// Shapes, in MATLAB's dimension order.

using Dims = std::vector<size_t>;

// MATLAB drops trailing singleton dimensions (a one-frame file has 480x640x3 images), so a
// dimension past the rank is 1.
size_t Dim(const Dims& dims, size_t k) { return k < dims.size() ? dims[k] : 1; }

// Saturates at SIZE_MAX, which every size limit rejects.
size_t NumElements(const Dims& dims) {
  size_t n = 1;
  for (size_t d : dims) {
    if (d != 0 && n > SIZE_MAX / d) return SIZE_MAX;
    n *= d;
  }
  return n;
}

Status TooLarge(size_t n, size_t limit, std::string_view what, const Where& where) {
  return Error(StatusCode::kCorruption, where,
               (n == SIZE_MAX ? std::string("overflowing") : std::to_string(n)) + " " +
                   std::string(what) + ", more than the limit of " + std::to_string(limit) +
                   " (corrupt sizes?)");
}

std::string ShapeString(const Dims& dims) {
  std::string out;
  for (size_t d : dims) {
    if (!out.empty()) out += "x";
    out += std::to_string(d);
  }
  return out.empty() ? "0x0" : out;
}

// Whether `dims` are exactly `expected`, allowing extra trailing ones.
bool HasShape(const Dims& dims, const Dims& expected) {
  if (dims.empty()) return false;
  for (size_t k = 0; k < std::max(dims.size(), expected.size()); ++k) {
    if (Dim(dims, k) != (k < expected.size() ? expected[k] : 1)) return false;
  }
  return true;
}

bool IsVector(const Dims& dims) {
  int non_singleton = 0;
  for (size_t d : dims) non_singleton += d != 1 ? 1 : 0;
  return !dims.empty() && non_singleton <= 1;
}

Status ShapeError(const Dims& dims, const std::string& expected, const Where& where) {
  return Error(StatusCode::kInvalidArgument, where,
               "shape " + ShapeString(dims) + ", expected " + expected);
}

Status ClassError(std::string_view got, std::string_view expected, const Where& where) {
  return Error(StatusCode::kInvalidArgument, where,
               "class " + std::string(got) + ", expected " + std::string(expected));
}

// ---------------------------------------------------------------------------------------------
// Strings. MATLAB stores char as UTF-16 code units; we hand out UTF-8.

void AppendUtf8(uint32_t cp, std::string* out) {
  if (cp < 0x80) {
    out->push_back(static_cast<char>(cp));
  } else if (cp < 0x800) {
    out->push_back(static_cast<char>(0xC0 | (cp >> 6)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else if (cp < 0x10000) {
    out->push_back(static_cast<char>(0xE0 | (cp >> 12)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  } else {
    out->push_back(static_cast<char>(0xF0 | (cp >> 18)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 12) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | ((cp >> 6) & 0x3F)));
    out->push_back(static_cast<char>(0x80 | (cp & 0x3F)));
  }
}

std::string Utf16ToUtf8(const uint16_t* units, size_t n) {
  constexpr uint32_t kReplacement = 0xFFFD;
  std::string out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    const uint32_t u = units[i];
    if (u >= 0xD800 && u < 0xDC00 && i + 1 < n && units[i + 1] >= 0xDC00 && units[i + 1] < 0xE000) {
      AppendUtf8(0x10000 + ((u - 0xD800) << 10) + (units[i + 1] - 0xDC00u), &out);
      ++i;
    } else if (u >= 0xD800 && u < 0xE000) {
      AppendUtf8(kReplacement, &out);
    } else {
      AppendUtf8(u, &out);
    }
  }
  return out;
}

std::string Utf32ToUtf8(const uint32_t* cps, size_t n) {
  std::string out;
  for (size_t i = 0; i < n; ++i) AppendUtf8(cps[i] <= 0x10FFFF ? cps[i] : 0xFFFD, &out);
  return out;
}

// Invalid UTF-8 bytes become U+FFFD rather than an error: names are data, not structure.
std::vector<uint16_t> Utf8ToUtf16(std::string_view s) {
  constexpr uint32_t kReplacement = 0xFFFD;
  std::vector<uint16_t> out;
  out.reserve(s.size());
  size_t i = 0;
  while (i < s.size()) {
    const auto b0 = static_cast<unsigned char>(s[i]);
    uint32_t cp = kReplacement;
    size_t len = 1;
    if (b0 < 0x80) {
      cp = b0;
    } else if ((b0 & 0xE0) == 0xC0) {
      len = 2;
    } else if ((b0 & 0xF0) == 0xE0) {
      len = 3;
    } else if ((b0 & 0xF8) == 0xF0) {
      len = 4;
    }
    if (len > 1) {
      if (i + len > s.size()) {
        len = 1;
      } else {
        cp = b0 & (0x7F >> len);
        for (size_t k = 1; k < len; ++k) {
          const auto b = static_cast<unsigned char>(s[i + k]);
          if ((b & 0xC0) != 0x80) {
            cp = kReplacement;
            len = 1;
            break;
          }
          cp = (cp << 6) | (b & 0x3F);
        }
      }
    }
    if (cp > 0x10FFFF || (cp >= 0xD800 && cp < 0xE000)) cp = kReplacement;
    if (cp >= 0x10000) {
      cp -= 0x10000;
      out.push_back(static_cast<uint16_t>(0xD800 + (cp >> 10)));
      out.push_back(static_cast<uint16_t>(0xDC00 + (cp & 0x3FF)));
    } else {
      out.push_back(static_cast<uint16_t>(cp));
    }
    i += len;
  }
  return out;
}

std::string ElementPrefix(size_t element) {
  return "element " + std::to_string(element + 1) + ": ";
}

// ---------------------------------------------------------------------------------------------
// Files: which MAT version, decided from the 128-byte header before any library sees the file.

enum class MatVersion { kV5, kV73 };

StatusOr<MatVersion> SniffMatVersion(const std::string& path) {
  const Where where{path};
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) return Error(StatusCode::kNotFound, where, "no such file");
  if (!std::filesystem::is_regular_file(status)) {
    return Error(StatusCode::kInvalidArgument, where, "not a regular file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error(StatusCode::kIOError, where, "cannot open for reading");
  unsigned char header[128] = {};
  in.read(reinterpret_cast<char*>(header), sizeof(header));
  if (in.gcount() != static_cast<std::streamsize>(sizeof(header))) {
    return Error(
        StatusCode::kCorruption, where,
        "shorter than a MAT header (" + std::to_string(in.gcount()) + " bytes; truncated?)");
  }
  // Bytes 124..127: version then the endian indicator 'MI', both as 16-bit integers.
  int version = 0;
  if (header[126] == 'I' && header[127] == 'M') {
    version = header[124] | (header[125] << 8);
  } else if (header[126] == 'M' && header[127] == 'I') {
    version = (header[124] << 8) | header[125];
  }
  if (version == 0x0100) return MatVersion::kV5;
  if (version == 0x0200) return MatVersion::kV73;
  return Error(StatusCode::kCorruption, where, "no MAT v5/v7.3 header (truncated or corrupt?)");
}

// Writes go to a sibling temp file that is renamed into place only after a clean close.
std::string PartialPath(const std::string& path) { return path + ".partial"; }

Status MoveIntoPlace(const std::string& partial, const std::string& path) {
  std::error_code ec;
  std::filesystem::rename(partial, path, ec);
  if (ec) {
    std::filesystem::remove(partial, ec);
    return Error(StatusCode::kIOError, Where{path}, "cannot rename from " + partial);
  }
  return Status::OK();
}

// ---------------------------------------------------------------------------------------------
// MAT v5 through matio. Handles are released through matio, so they must be destroyed while a
// MatioCall is alive.

struct MatFileCloser {
  void operator()(mat_t* mat) const {
    if (mat != nullptr) Mat_Close(mat);
  }
};
using MatFile = std::unique_ptr<mat_t, MatFileCloser>;

struct MatVarFreer {
  void operator()(matvar_t* var) const {
    if (var != nullptr) Mat_VarFree(var);
  }
};
using MatVar = std::unique_ptr<matvar_t, MatVarFreer>;

std::string_view ClassName(matio_classes class_type) {
  switch (class_type) {
    case MAT_C_EMPTY: return "empty";
    case MAT_C_CELL: return "cell";
    case MAT_C_STRUCT: return "struct";
    case MAT_C_OBJECT: return "object";
    case MAT_C_CHAR: return "char";
    case MAT_C_SPARSE: return "sparse";
    case MAT_C_DOUBLE: return "double";
    case MAT_C_SINGLE: return "single";
    case MAT_C_INT8: return "int8";
    case MAT_C_UINT8: return "uint8";
    case MAT_C_INT16: return "int16";
    case MAT_C_UINT16: return "uint16";
    case MAT_C_INT32: return "int32";
    case MAT_C_UINT32: return "uint32";
    case MAT_C_INT64: return "int64";
    case MAT_C_UINT64: return "uint64";
    case MAT_C_FUNCTION: return "function";
    case MAT_C_OPAQUE: return "opaque";
  }
  return "unknown";
}

// The element type matio converts a numeric class's data to when reading it.
matio_types ClassDataType(matio_classes class_type) {
  switch (class_type) {
    case MAT_C_DOUBLE: return MAT_T_DOUBLE;
    case MAT_C_SINGLE: return MAT_T_SINGLE;
    case MAT_C_INT8: return MAT_T_INT8;
    case MAT_C_UINT8: return MAT_T_UINT8;
    case MAT_C_INT16: return MAT_T_INT16;
    case MAT_C_UINT16: return MAT_T_UINT16;
    case MAT_C_INT32: return MAT_T_INT32;
    case MAT_C_UINT32: return MAT_T_UINT32;
    case MAT_C_INT64: return MAT_T_INT64;
    case MAT_C_UINT64: return MAT_T_UINT64;
    default: return MAT_T_UNKNOWN;
  }
}

Dims DimsOf(const matvar_t* var) { return Dims(var->dims, var->dims + std::max(var->rank, 0)); }

StatusOr<MatFile> OpenMat5(const std::string& path, const MatioCall& call) {
  MatFile mat(Mat_Open(path.c_str(), MAT_ACC_RDONLY));
  if (mat == nullptr || Mat_GetVersion(mat.get()) != MAT_FT_MAT5) {
    return MatioFailure(StatusCode::kCorruption, Where{path},
                        "not a readable MAT v5 file (truncated or corrupt?)", call);
  }
  return mat;
}

// A whole variable. The info read first tells a missing variable (NotFound) from one that fails
// to decode.
StatusOr<MatVar> ReadMat5Variable(mat_t* mat, const Where& where, const MatioCall& call) {
  const std::string name(where.variable);
  MatVar info(Mat_VarReadInfo(mat, name.c_str()));
  if (info == nullptr) {
    if (call.logged()) {
      return MatioFailure(StatusCode::kCorruption, where, "cannot read variable info", call);
    }
    return Error(StatusCode::kNotFound, where, "missing");
  }
  // Every element of a dense array takes at least a byte of an uncompressed file, so a shape
  // beyond the file's size is a corrupt header (matio would allocate for it and read what is there).
  const bool dense = info->class_type == MAT_C_CHAR ||
                     (info->class_type >= MAT_C_DOUBLE && info->class_type <= MAT_C_UINT64);
  if (dense && info->compression == MAT_COMPRESSION_NONE) {
    std::error_code ec;
    const uintmax_t file_size = std::filesystem::file_size(std::string(where.path), ec);
    const size_t n = NumElements(DimsOf(info.get()));
    if (!ec && n > file_size) {
      return Error(StatusCode::kCorruption, where,
                   "shape " + ShapeString(DimsOf(info.get())) + " has more elements than the " +
                       std::to_string(file_size) + " bytes of the file (truncated or corrupt?)");
    }
  }
  info.reset();
  // matio reads a truncated compressed variable up to the end of the file, logs it and returns
  // the variable with the rest of its data left as it was allocated: a log line means corrupt.
  const size_t logged_before = call.log_lines();
  MatVar var(Mat_VarRead(mat, name.c_str()));
  if (var == nullptr || call.log_lines() > logged_before) {
    return MatioFailure(StatusCode::kCorruption, where, "cannot read data", call);
  }
  return var;
}

StatusOr<std::string> Mat5CharToString(const matvar_t* var, const Where& where, size_t element) {
  const std::string at = ElementPrefix(element);
  if (var == nullptr) return Error(StatusCode::kInvalidArgument, where, at + "missing cell");
  if (var->class_type != MAT_C_CHAR) {
    return Error(StatusCode::kInvalidArgument, where,
                 at + "class " + std::string(ClassName(var->class_type)) + ", expected char");
  }
  const Dims dims = DimsOf(var);
  const size_t n = NumElements(dims);
  if (n == 0) return std::string();
  if (!IsVector(dims)) {
    return Error(StatusCode::kInvalidArgument, where,
                 at + "char array " + ShapeString(dims) + ", expected a row vector");
  }
  if (var->data == nullptr) return Error(StatusCode::kCorruption, where, at + "char data missing");
  // matio sizes the buffer from the data element's byte count, not from the dimensions, so a
  // corrupt file can claim more characters than it holds.
  const size_t unit = Mat_SizeOf(var->data_type);
  if (unit != 0 && var->nbytes / unit < n) {
    return Error(StatusCode::kCorruption, where,
                 at + "char array " + ShapeString(dims) + " holds only " +
                     std::to_string(var->nbytes) + " bytes of data");
  }
  switch (unit) {
    case 1: return std::string(static_cast<const char*>(var->data), n);
    case 2: return Utf16ToUtf8(static_cast<const uint16_t*>(var->data), n);
    case 4: return Utf32ToUtf8(static_cast<const uint32_t*>(var->data), n);
    default: break;
  }
  return Error(StatusCode::kInvalidArgument, where, at + "char data of unsupported encoding");
}

StatusOr<std::vector<std::string>> Mat5CellToStrings(const matvar_t* cell, const Where& where) {
  if (cell->class_type != MAT_C_CELL) return ClassError(ClassName(cell->class_type), "cell", where);
  const Dims dims = DimsOf(cell);
  if (!IsVector(dims)) return ShapeError(dims, "a 1xN or Nx1 cell array", where);
  const size_t n = NumElements(dims);
  std::vector<std::string> out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    // Mat_VarGetCell takes a non-const matvar but only reads it.
    const matvar_t* element = Mat_VarGetCell(const_cast<matvar_t*>(cell), static_cast<int>(i));
    HS_ASSIGN_OR_RETURN(std::string s, Mat5CharToString(element, where, i));
    out.push_back(std::move(s));
  }
  return out;
}

// Every element of a real numeric v5 variable, in MATLAB's column-major order.
StatusOr<std::vector<double>> Mat5NumericValues(const matvar_t* var, const Where& where) {
  if (var->isComplex || var->isLogical || var->class_type < MAT_C_DOUBLE ||
      var->class_type > MAT_C_UINT64) {
    return ClassError(var->isLogical ? "logical" : ClassName(var->class_type),
                      "a real numeric class", where);
  }
  const Dims dims = DimsOf(var);
  const size_t n = NumElements(dims);
  if (n > 0 && var->data == nullptr) {
    return Error(StatusCode::kCorruption, where, "numeric data missing");
  }
  const size_t unit = Mat_SizeOf(ClassDataType(var->class_type));
  if (n > 0 && (var->data_size != static_cast<int>(unit) || var->nbytes / unit < n)) {
    return Error(StatusCode::kCorruption, where,
                 "shape " + ShapeString(dims) + " holds only " + std::to_string(var->nbytes) +
                     " bytes of data");
  }
  std::vector<double> out(n);
  auto convert = [&](const auto* p) {
    for (size_t i = 0; i < n; ++i) out[i] = static_cast<double>(p[i]);
  };
  switch (var->class_type) {
    case MAT_C_DOUBLE: convert(static_cast<const double*>(var->data)); break;
    case MAT_C_SINGLE: convert(static_cast<const float*>(var->data)); break;
    case MAT_C_INT8: convert(static_cast<const int8_t*>(var->data)); break;
    case MAT_C_UINT8: convert(static_cast<const uint8_t*>(var->data)); break;
    case MAT_C_INT16: convert(static_cast<const int16_t*>(var->data)); break;
    case MAT_C_UINT16: convert(static_cast<const uint16_t*>(var->data)); break;
    case MAT_C_INT32: convert(static_cast<const int32_t*>(var->data)); break;
    case MAT_C_UINT32: convert(static_cast<const uint32_t*>(var->data)); break;
    case MAT_C_INT64: convert(static_cast<const int64_t*>(var->data)); break;
    case MAT_C_UINT64: convert(static_cast<const uint64_t*>(var->data)); break;
    default: break;
  }
  return out;
}

StatusOr<std::vector<double>> Mat5VectorAsDoubles(const matvar_t* var, const Where& where) {
  HS_ASSIGN_OR_RETURN(std::vector<double> values, Mat5NumericValues(var, where));
  const Dims dims = DimsOf(var);
  if (!IsVector(dims)) return ShapeError(dims, "a 1xN or Nx1 vector", where);
  return values;
}

// ---------------------------------------------------------------------------------------------
// MAT v7.3 through HDF5. A v7.3 variable is a dataset (or a group, for structs) named after it,
// with a MATLAB_class attribute; dimensions are MATLAB's reversed; an empty array is stored as
// its dimension vector with MATLAB_empty = 1; a cell is a dataset of object references.

// An HDF5 identifier and the function that releases it. Destroy under a MatioCall.
class H5Id {
 public:
  H5Id() = default;
  H5Id(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  H5Id(H5Id&& other) noexcept : id_(std::exchange(other.id_, -1)), close_(other.close_) {}
  H5Id& operator=(H5Id&& other) noexcept {
    if (this != &other) {
      Reset();
      id_ = std::exchange(other.id_, -1);
      close_ = other.close_;
    }
    return *this;
  }
  ~H5Id() { Reset(); }
  void Reset() {
    if (id_ >= 0 && close_ != nullptr) close_(id_);
    id_ = -1;
  }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  hid_t id_ = -1;
  herr_t (*close_)(hid_t) = nullptr;
};

// Where each chunk of a chunked frame array is stored, read once from the file's chunk B-tree
// (H5MetadataCheck::ReadChunkIndex): reading a frame is then a lookup here. HDF5 1.10 has no
// cheap way to give it: H5Dget_chunk_info_by_coord walks the B-tree from its first chunk on every
// call and H5Dget_storage_size walks all of it, so reading frame i cost O(i) and a 1449-frame
// import O(N^2) (hours for NYU's file).
struct ChunkIndex {
  static constexpr uint64_t kAbsent = ~uint64_t{0};
  struct Entry {
    uint64_t address = kAbsent;  // relative to the base (the user block's end), as HDF5's
    uint32_t size = 0;           // stored bytes
    uint32_t mask = 0;           // bit i: filter i skipped
  };
  std::vector<hsize_t> chunk;   // a chunk's sides, HDF5's order
  std::vector<hsize_t> grid;    // chunks along each dimension
  std::vector<Entry> entries;   // one a grid cell, the last dimension fastest
  uint64_t stored_bytes = 0;    // the chunks' stored sizes, summed
  uint64_t nodes_read = 0;      // B-tree nodes read to build it

  // The chunk at grid coordinates `at`.
  const Entry& At(const std::vector<hsize_t>& at) const {
    uint64_t cell = 0;
    for (size_t k = 0; k < grid.size(); ++k) cell = cell * grid[k] + at[k];
    return entries[cell];
  }
};

// HDF5 1.10 trusts parts of a file's metadata that a damaged file gets wrong, and fuzzing found
// two that cost more than an error: a local heap's free list that comes back to a block it
// passed (HDF5 allocates list nodes until memory runs out: 8 GB from a 27 KB file, inside
// H5Lexists), and an attribute message whose name, datatype and dataspace are longer than the
// message (HDF5 decodes past it, into freed or foreign memory: ASan reports under H5Aexists). So
// the metadata is walked here first: from the superblock (version 0 or 1, the ones with a root
// symbol table entry; MATLAB writes version 0) to the root group's cached B-tree and heap, through
// the B-tree's symbol nodes to every object's header (version 1, and its continuation chunks)
// and to every subgroup whose entry caches its B-tree and heap (#refs#, which holds the cells'
// strings). Anything the walk cannot follow is left to HDF5, which refuses it or not as before;
// only what the format forbids is refused here, so no valid file is. The walk is capped in reads.
class H5MetadataCheck {
 public:
  H5MetadataCheck(const std::string& path, uint64_t file_size)
      : path_(path), file_size_(file_size), in_(path, std::ios::binary) {}

  // The whole walk, from the root group.
  Status Run() {
    if (!Locate()) return Status::OK();
    const uint64_t root_header = base_ + Le(4 * so_ + so_, so_);
    uint64_t btree = 0, heap = 0;
    const bool cached = CachedGroup(4 * so_, &btree, &heap);
    HS_RETURN_IF_ERROR(Header(root_header, 0));
    return cached ? Group(btree, heap, 0) : Status::OK();
  }

  // The objects at these addresses (relative to the base, as object references store them),
  // and what they reach.
  Status RunAt(const std::vector<uint64_t>& addresses) {
    if (!Locate()) return Status::OK();
    for (uint64_t a : addresses)
      if (a < file_size_ - base_) HS_RETURN_IF_ERROR(Header(base_ + a, 0));
    return Status::OK();
  }

  // An attribute's stored value, as FindAttribute reads it.
  struct AttributeValue {
    int type_class = -1;  // HDF5's datatype class: 0 integer, 1 float, 3 string
    uint64_t size = 0;    // bytes an element
    bool is_signed = false;
    std::string bytes;    // the elements
  };

  // The attribute `name` of the object whose header is at `address` (relative to the base, as
  // H5Oget_info gives it), read from the file here, after the same checks as the walk's; nullopt
  // when the object has none. `*readable` is false when the header or the attribute is one this
  // does not read (a version 2 header, a shared message, a big-endian or other class of value):
  // HDF5 must read it then. A version 1 header this cannot follow is Corruption, not HDF5's.
  StatusOr<std::optional<AttributeValue>> FindAttribute(uint64_t address, std::string_view name,
                                                        bool* readable) {
    *readable = false;
    if (!Locate()) return std::optional<AttributeValue>();
    const uint64_t header = base_ + address;
    HS_ASSIGN_OR_RETURN(const std::optional<std::vector<Message>> messages, Messages(header));
    if (!messages) return std::optional<AttributeValue>();  // version 2
    std::optional<AttributeValue> found;
    for (const Message& m : *messages) {
      if (m.type != 0x0c) continue;
      if ((m.flags & 0x02) != 0) return std::optional<AttributeValue>();  // shared
      const std::string& message = m.body;
      // Attribute() passes over what it cannot read; here that is Corruption.
      if (message.size() < 9 || message[0] < 1 || message[0] > 3)
        return HeaderCorrupt(header, "has an attribute of no known version or layout");
      HS_RETURN_IF_ERROR(Attribute(header, message));
      b_ = message;
      const int version = static_cast<unsigned char>(b_[0]);
      const auto padded = [version](uint64_t n) { return version == 1 ? (n + 7) / 8 * 8 : n; };
      const uint64_t name_size = Le(2, 2), datatype = Le(4, 2), dataspace = Le(6, 2);
      const uint64_t name_at = version == 3 ? 9 : 8;
      std::string stored = message.substr(name_at, name_size);
      stored.resize(std::strlen(stored.c_str()));
      if (stored != name) continue;
      if (version < 1 || version > 3 || datatype < 8 || dataspace < 2)
        return HeaderCorrupt(header, "has an attribute of no known version or layout");
      const uint64_t datatype_at = name_at + padded(name_size);
      const uint64_t dataspace_at = datatype_at + padded(datatype);
      const uint64_t value_at = dataspace_at + padded(dataspace);
      AttributeValue v;
      v.type_class = static_cast<unsigned char>(b_[datatype_at]) & 0x0f;
      const int bits = static_cast<unsigned char>(b_[datatype_at + 1]);
      v.size = Le(datatype_at + 4, 4);
      v.is_signed = v.type_class == 0 && (bits & 0x08) != 0;
      const int space_version = static_cast<unsigned char>(b_[dataspace_at]);
      const uint64_t rank = static_cast<unsigned char>(b_[dataspace_at + 1]);
      const uint64_t dims_at = space_version == 1 ? 8 : 4;
      if ((space_version != 1 && space_version != 2) || dims_at + rank * sl_ > dataspace)
        return HeaderCorrupt(header, "has an attribute with a damaged dataspace");
      if ((v.type_class != 0 && v.type_class != 1 && v.type_class != 3) ||
          (v.type_class != 3 && (bits & 0x01) != 0) ||  // big-endian numbers
          (space_version == 2 && static_cast<unsigned char>(b_[dataspace_at + 3]) == 2))
        return std::optional<AttributeValue>();  // for HDF5 to read
      uint64_t elements = 1;
      for (uint64_t r = 0; r < rank; ++r) {
        const uint64_t d = Le(dataspace_at + dims_at + r * sl_, sl_);
        if (d != 0 && elements > (message.size() / d))
          return HeaderCorrupt(header, "has an attribute whose value is larger than its message");
        elements *= d;
      }
      // Attribute() checked that the value fits in the message.
      v.bytes = message.substr(value_at, elements * v.size);
      found = std::move(v);
    }
    *readable = true;
    return found;
  }

  // The chunk index of the dataset whose object header is at `address` (relative to the base,
  // as H5Oget_info gives it), an array of `dims` in chunks of `chunk` (both in HDF5's order), read
  // in one pass: its data layout message (version 3, chunked: what MATLAB and matio write) names
  // a version 1 B-tree whose leaves' keys give each chunk's place, stored size and filter mask.
  // nullopt when the layout is another (a version 2 header, a version 4 layout and its other
  // indices, a chunk shape other than `chunk`): HDF5 then finds each chunk. A tree that is not
  // one (a node without its signature, of another type or level, visited twice) or that names a
  // chunk off the array's chunk grid or twice is Corruption. Chunks the tree does not name are
  // left absent: reading one is the reader's error. `where` names the array in messages.
  StatusOr<std::optional<ChunkIndex>> ReadChunkIndex(uint64_t address,
                                                     const std::vector<hsize_t>& dims,
                                                     const std::vector<hsize_t>& chunk,
                                                     const Where& where) {
    if (!Locate() || address >= file_size_ - base_) return std::optional<ChunkIndex>();
    const uint64_t header = base_ + address;
    HS_ASSIGN_OR_RETURN(const std::optional<std::vector<Message>> messages, Messages(header));
    if (!messages) return std::optional<ChunkIndex>();
    const size_t rank = dims.size();
    const Message* layout = nullptr;
    for (const Message& m : *messages)
      if (m.type == 0x08 && layout == nullptr) layout = &m;
    // Version 3, class 2 (chunked): dimensionality (rank + 1, the last the element size), the
    // B-tree's address, then the chunk's sides (4 bytes each).
    if (layout == nullptr || rank == 0 || layout->body.size() < 3 + so_ ||
        layout->body[0] != 3 || layout->body[1] != 2 ||
        static_cast<unsigned char>(layout->body[2]) != rank + 1 ||
        layout->body.size() < 3 + so_ + 4 * (rank + 1))
      return std::optional<ChunkIndex>();
    b_ = layout->body;
    for (size_t k = 0; k < rank; ++k)
      if (Le(3 + so_ + 4 * k, 4) != chunk[k]) return std::optional<ChunkIndex>();
    const uint64_t root = Le(3, so_);
    const auto corrupt = [&](uint64_t node, const std::string& problem) {
      return Error(StatusCode::kCorruption, where,
                   "the chunk index's B-tree node at byte " + std::to_string(node) + " " +
                       problem + " (corrupt file)");
    };
    ChunkIndex index;
    index.chunk = chunk;
    index.grid.resize(rank);
    uint64_t cells = 1;
    for (size_t k = 0; k < rank; ++k) {
      if (chunk[k] == 0) return std::optional<ChunkIndex>();
      index.grid[k] = (dims[k] + chunk[k] - 1) / chunk[k];
      if (index.grid[k] != 0 && cells > (uint64_t{1} << 32) / index.grid[k])
        return std::optional<ChunkIndex>();
      cells *= index.grid[k];
    }
    index.entries.assign(cells, ChunkIndex::Entry{});
    const uint64_t undefined = so_ == 8 ? ~uint64_t{0} : 0xffffffffu;  // HDF5's undefined address
    if (root == undefined) return std::optional<ChunkIndex>(std::move(index));  // nothing written
    // Each node is read once; a tree of `cells` leaves' worth of entries has fewer nodes.
    const size_t key_size = 8 + 8 * (rank + 1);
    const uint64_t max_nodes = 2 * cells + 16;
    std::set<uint64_t> seen;
    std::vector<std::pair<uint64_t, int>> pending{{root, -1}};  // (address, expected level)
    max_reads_ = reads_ + 2 * max_nodes + 16;
    while (!pending.empty()) {
      const auto [relative, expected_level] = pending.back();
      pending.pop_back();
      const uint64_t node = base_ + relative;
      if (relative >= file_size_ - base_) return corrupt(node, "is past the end of the file");
      if (!seen.insert(node).second) return corrupt(node, "is reached twice (a loop)");
      if (seen.size() > max_nodes) return corrupt(node, "is one node too many for the array");
      if (!Read(node, 8 + 2 * so_)) return corrupt(node, "runs past the end of the file");
      if (b_.compare(0, 4, "TREE") != 0 || b_[4] != 1)
        return corrupt(node, "is not a chunk B-tree node");
      const int level = static_cast<unsigned char>(b_[5]);
      const uint64_t entries = Le(6, 2);
      if (expected_level >= 0 && level != expected_level)
        return corrupt(node, "is at level " + std::to_string(level) + " under a node at level " +
                                 std::to_string(expected_level + 1));
      if (!Read(node + 8 + 2 * so_, entries * (key_size + so_) + key_size))
        return corrupt(node, "runs past the end of the file");
      ++index.nodes_read;
      for (uint64_t e = 0; e < entries; ++e) {
        const size_t key = e * (key_size + so_);
        const uint64_t child = Le(key + key_size, so_);
        if (level > 0) {
          pending.emplace_back(child, level - 1);
          continue;
        }
        uint64_t cell = 0;
        for (size_t k = 0; k <= rank; ++k) {
          const uint64_t offset = Le(key + 8 + 8 * k, 8);
          if (k == rank) {
            if (offset != 0) return corrupt(node, "names a chunk at a nonzero element offset");
            break;
          }
          if (offset >= dims[k] || offset % chunk[k] != 0)
            return corrupt(node, "names a chunk off the array's chunk grid");
          cell = cell * index.grid[k] + offset / chunk[k];
        }
        ChunkIndex::Entry& entry = index.entries[cell];
        if (entry.address != ChunkIndex::kAbsent)
          return corrupt(node, "names one chunk twice");
        entry.address = child;
        entry.size = static_cast<uint32_t>(Le(key, 4));
        entry.mask = static_cast<uint32_t>(Le(key + 4, 4));
        index.stored_bytes += entry.size;
      }
    }
    return std::optional<ChunkIndex>(std::move(index));
  }

 private:
  // Finds and reads the superblock; false when the walk cannot or need not go on.
  bool Locate() {
    if (!in_) return false;  // HDF5 reports what it cannot open
    // The superblock is at 0, 512, 1024, 2048, ... (after a user block; MATLAB's is 512 bytes).
    uint64_t sb = 0;
    for (;; sb = sb == 0 ? 512 : sb * 2) {
      if (sb + 8 > file_size_) return false;
      if (Read(sb, 8) && b_ == std::string_view("\x89HDF\r\n\x1a\n", 8)) break;
    }
    if (!Read(sb, 24)) return false;
    const int version = static_cast<unsigned char>(b_[8]);
    so_ = static_cast<unsigned char>(b_[13]);
    sl_ = static_cast<unsigned char>(b_[14]);
    if (version > 1 || (so_ != 4 && so_ != 8) || (sl_ != 4 && sl_ != 8)) return false;
    // Base, free-space, end-of-file and driver addresses, then the root's symbol table entry.
    const uint64_t fields = sb + 24 + (version == 1 ? 4 : 0);
    if (!Read(fields, 4 * so_ + EntrySize())) return false;
    // Addresses count from the superblock: HDF5 takes its position as the base address when
    // the stored base address says otherwise.
    base_ = sb;
    truncated_ = Le(2 * so_, so_) > file_size_;
    return true;
  }

 public:
  // Whether the file is shorter than its superblock says (the writers here store the end as a
  // file offset).
  bool IsTruncated() { return Locate() && truncated_; }

 private:
  bool truncated_ = false;

  static constexpr uint64_t kFreeEnd = 1;  // HDF5's end of a free list on disk (H5HL_FREE_NULL)

  static constexpr int kMaxDepth = 16;
  static constexpr int kMaxNodes = 100000;
  static constexpr size_t kMaxChunks = 64;

  size_t EntrySize() const { return 2 * so_ + 8 + 16; }
  uint64_t Le(size_t at, size_t n) const {
    uint64_t v = 0;
    for (size_t i = n; i-- > 0;) v = (v << 8) | static_cast<unsigned char>(b_[at + i]);
    return v;
  }
  bool Read(uint64_t offset, size_t n) {
    if (offset > file_size_ || n > file_size_ - offset || ++reads_ > max_reads_) return false;
    b_.assign(n, '\0');
    in_.clear();
    in_.seekg(static_cast<std::streamoff>(offset));
    in_.read(b_.data(), static_cast<std::streamsize>(n));
    return in_.gcount() == static_cast<std::streamsize>(n);
  }
  Status HeaderCorrupt(uint64_t header, const std::string& what) const {
    return Error(StatusCode::kCorruption, Where{path_},
                 "the object header at byte " + std::to_string(header) + " " + what +
                     " (corrupt file)");
  }

  // One message of an object header: its type, flags and body.
  struct Message {
    uint64_t type = 0;
    int flags = 0;
    std::string body;
  };
  // The messages of the version 1 object header at byte `header`, its continuation chunks
  // followed (at most kMaxChunks); nullopt for a version 2 header ("OHDR"). A header this cannot
  // follow (past the file, of no version HDF5 writes, a message overrunning its chunk or not
  // padded to 8 bytes) is Corruption, not HDF5's to decode.
  StatusOr<std::optional<std::vector<Message>>> Messages(uint64_t header) {
    if (header >= file_size_ || !Read(header, 16)) return HeaderCorrupt(header, "is past the file");
    if (b_.compare(0, 4, "OHDR") == 0) return std::optional<std::vector<Message>>();
    if (b_[0] != 1) return HeaderCorrupt(header, "is of no version HDF5 writes");
    std::vector<std::pair<uint64_t, uint64_t>> chunks{{header + 16, Le(8, 4)}};
    std::vector<Message> messages;
    for (size_t c = 0; c < chunks.size() && c < kMaxChunks; ++c) {
      if (!Read(chunks[c].first, chunks[c].second))
        return HeaderCorrupt(header, "continues past the file");
      const std::string chunk = b_;
      for (size_t p = 0; p + 8 <= chunk.size();) {
        b_ = chunk;
        const uint64_t type = Le(p, 2), length = Le(p + 2, 2);
        const int flags = static_cast<unsigned char>(chunk[p + 4]);
        const size_t body = p + 8;
        if (length > chunk.size() - body || length % 8 != 0)
          return HeaderCorrupt(header,
                               "has a message that overruns its chunk or is not padded to 8 bytes");
        if (type == 0x10 && length >= so_ + sl_)
          chunks.emplace_back(base_ + Le(body, so_), Le(body + so_, sl_));
        messages.push_back(Message{type, flags, chunk.substr(body, length)});
        p = body + length;
      }
    }
    return std::optional<std::vector<Message>>(std::move(messages));
  }

  // A symbol table entry at `at` of b_: link name offset, object header address, cache type,
  // reserved, scratch pad (for cache type 1: the group's B-tree and heap addresses).
  bool CachedGroup(size_t at, uint64_t* btree, uint64_t* heap) const {
    if (Le(at + 2 * so_, 4) != 1) return false;
    *btree = base_ + Le(at + 2 * so_ + 8, so_);
    *heap = base_ + Le(at + 2 * so_ + 8 + so_, so_);
    return true;
  }

  Status Group(uint64_t btree, uint64_t heap, int depth) {
    if (depth > kMaxDepth || !groups_.insert(btree).second) return Status::OK();
    HS_RETURN_IF_ERROR(Heap(heap));
    return Node(btree, depth, 0);
  }

  // A local heap: "HEAP", version 0, data segment size, free list head, data segment address.
  Status Heap(uint64_t heap) {
    if (!Read(heap, 8 + 2 * sl_ + so_) || b_.compare(0, 4, "HEAP") != 0) return Status::OK();
    const uint64_t data_size = Le(8, sl_), data = base_ + Le(8 + 2 * sl_, so_);
    // HDF5 allocates the data segment at its stated size before reading it, unchecked (a NULL
    // from a failed allocation is then written to).
    if (data < base_ || data > file_size_ || data_size > file_size_ - data)
      return Error(StatusCode::kCorruption, Where{path_},
                   "a group's local heap (at byte " + std::to_string(heap) + ") says its " +
                       std::to_string(data_size) + " bytes of names are at byte " +
                       std::to_string(data) + ", past the end of the file (" +
                       std::to_string(file_size_) + " bytes)");
    std::set<uint64_t> seen;
    uint64_t block = Le(8 + sl_, sl_);
    while (block != kFreeEnd && block < data_size && Read(data + block, 2 * sl_)) {
      if (!seen.insert(block).second)
        return Error(StatusCode::kCorruption, Where{path_},
                     "a group's local heap (at byte " + std::to_string(heap) +
                         ") has a free list that loops back to offset " + std::to_string(block) +
                         " (corrupt file; HDF5 would allocate without end)");
      block = Le(0, sl_);
    }
    return Status::OK();
  }

  // A group B-tree node ("TREE", type 0): children are nodes below level 0, symbol nodes at it.
  Status Node(uint64_t node, int depth, int level_depth) {
    if (level_depth > kMaxDepth || !nodes_.insert(node).second) return Status::OK();
    if (!Read(node, 8 + 2 * so_) || b_.compare(0, 4, "TREE") != 0 || b_[4] != 0)
      return Status::OK();
    const int level = static_cast<unsigned char>(b_[5]);
    const uint64_t entries = Le(6, 2);
    const uint64_t first = node + 8 + 2 * so_;
    if (!Read(first, sl_ + entries * (so_ + sl_))) return Status::OK();
    std::vector<uint64_t> children;
    for (uint64_t i = 0; i < entries; ++i) children.push_back(base_ + Le(sl_ + i * (so_ + sl_), so_));
    for (uint64_t child : children) {
      if (level > 0) {
        HS_RETURN_IF_ERROR(Node(child, depth, level_depth + 1));
      } else {
        HS_RETURN_IF_ERROR(Symbols(child, depth));
      }
    }
    return Status::OK();
  }

  // A symbol node ("SNOD", version 1): its entries; the subgroups among them are walked.
  Status Symbols(uint64_t snod, int depth) {
    if (!nodes_.insert(snod).second || !Read(snod, 8) || b_.compare(0, 4, "SNOD") != 0)
      return Status::OK();
    const uint64_t count = Le(6, 2);
    if (!Read(snod + 8, count * EntrySize())) return Status::OK();
    std::vector<std::pair<uint64_t, uint64_t>> groups;
    std::vector<uint64_t> headers;
    for (uint64_t i = 0; i < count; ++i) {
      headers.push_back(base_ + Le(i * EntrySize() + so_, so_));
      uint64_t btree = 0, heap = 0;
      if (CachedGroup(i * EntrySize(), &btree, &heap)) groups.emplace_back(btree, heap);
    }
    for (uint64_t header : headers) HS_RETURN_IF_ERROR(Header(header, depth));
    for (const auto& [btree, heap] : groups) HS_RETURN_IF_ERROR(Group(btree, heap, depth + 1));
    return Status::OK();
  }

  // A version 1 object header: version, reserved, message count (2), reference count (4), size
  // of the first chunk (4), padding (4), then the chunk; continuation messages name the others.
  Status Header(uint64_t header, int depth) {
    if (!headers_.insert(header).second || !Read(header, 16) || b_[0] != 1) return Status::OK();
    std::vector<std::pair<uint64_t, uint64_t>> chunks{{header + 16, Le(8, 4)}}, tables;
    for (size_t c = 0; c < chunks.size() && c < kMaxChunks; ++c)
      HS_RETURN_IF_ERROR(Chunk(header, chunks[c].first, chunks[c].second, &chunks, &tables));
    for (const auto& [btree, heap] : tables) HS_RETURN_IF_ERROR(Group(btree, heap, depth + 1));
    return Status::OK();
  }

  // The messages of one chunk: type (2), size (2), flags (1), reserved (3), then the message.
  Status Chunk(uint64_t header, uint64_t at, uint64_t size,
               std::vector<std::pair<uint64_t, uint64_t>>* chunks,
               std::vector<std::pair<uint64_t, uint64_t>>* tables) {
    if (!Read(at, size)) return Status::OK();
    const std::string chunk = b_;
    for (size_t p = 0; p + 8 <= chunk.size();) {
      b_ = chunk;
      const uint64_t type = Le(p, 2), length = Le(p + 2, 2);
      const size_t body = p + 8;
      if (length > chunk.size() - body) return Status::OK();  // HDF5 refuses it itself
      // Version 1 pads every message to a multiple of 8 bytes; HDF5 does not check, and decodes
      // the messages after a misaligned one from the wrong bytes.
      if (length % 8 != 0)
        return Error(StatusCode::kCorruption, Where{path_},
                     "the object header at byte " + std::to_string(header) + " has a message of " +
                         std::to_string(length) +
                         " bytes, not a multiple of 8 as version 1 requires (corrupt file)");
      if (type == 0x0c) HS_RETURN_IF_ERROR(Attribute(header, chunk.substr(body, length)));
      if (type == 0x10 && length >= so_ + sl_)
        chunks->emplace_back(base_ + Le(body, so_), Le(body + so_, sl_));
      // A group's symbol table message: its B-tree and heap, which HDF5 follows for every name
      // looked up in it (an undefined address too: it then reads from nowhere).
      if (type == 0x11 && length >= 2 * so_) {
        const uint64_t btree = Le(body, so_), heap = Le(body + so_, so_);
        if (btree >= file_size_ - base_ || heap >= file_size_ - base_)
          return Error(StatusCode::kCorruption, Where{path_},
                       "the group at byte " + std::to_string(header) +
                           " has its names' B-tree or heap outside the file (corrupt file)");
        tables->emplace_back(base_ + btree, base_ + heap);
      }
      p = body + length;
    }
    return Status::OK();
  }

  // An attribute message: version, flags (reserved in 1), the sizes of its name, datatype and
  // dataspace (2 each), an encoding byte in version 3, then the three (each padded to 8 bytes
  // in version 1), then the value. The three must fit in the message.
  Status Attribute(uint64_t header, const std::string& message) {
    if (message.size() < 8) return Status::OK();
    b_ = message;
    const int version = static_cast<unsigned char>(b_[0]);
    if (version < 1 || version > 3) return Status::OK();
    const auto padded = [version](uint64_t n) { return version == 1 ? (n + 7) / 8 * 8 : n; };
    const uint64_t name = Le(2, 2), datatype = Le(4, 2), dataspace = Le(6, 2);
    const uint64_t datatype_at = (version == 3 ? 9 : 8) + padded(name);
    const uint64_t dataspace_at = datatype_at + padded(datatype);
    uint64_t need = dataspace_at + padded(dataspace);
    // The value: for fixed-size numbers and strings (what MATLAB's attributes are), the element
    // size (the datatype's bytes 4-7) times the dataspace's elements (its dimensions follow a
    // header of 8 bytes in version 1, 4 in version 2).
    if (need <= message.size() && datatype >= 8 && dataspace >= 2) {
      const int type_class = static_cast<unsigned char>(b_[datatype_at]) & 0x0f;
      const int space_version = static_cast<unsigned char>(b_[dataspace_at]);
      const uint64_t rank = static_cast<unsigned char>(b_[dataspace_at + 1]);
      const uint64_t dims_at = space_version == 1 ? 8 : 4;
      if ((type_class == 0 || type_class == 1 || type_class == 3) &&
          (space_version == 1 || space_version == 2) && dims_at + rank * sl_ <= dataspace) {
        long double elements = 1;
        for (uint64_t r = 0; r < rank; ++r)
          elements *= static_cast<long double>(Le(dataspace_at + dims_at + r * sl_, sl_));
        if (space_version == 2 && static_cast<unsigned char>(b_[dataspace_at + 3]) == 2)
          elements = 0;  // a null dataspace holds nothing
        const long double value = elements * static_cast<long double>(Le(datatype_at + 4, 4));
        if (static_cast<long double>(need) + value > static_cast<long double>(message.size()))
          need = message.size() + 1;
      }
    }
    if (need > message.size())
      return Error(StatusCode::kCorruption, Where{path_},
                   "the object header at byte " + std::to_string(header) +
                       " has an attribute whose name, datatype and dataspace (and value) take " +
                       "more than its " + std::to_string(message.size()) +
                       "-byte message (corrupt file)");
    return Status::OK();
  }

  const std::string& path_;
  const uint64_t file_size_;
  std::ifstream in_;
  std::string b_;
  size_t so_ = 8, sl_ = 8;
  uint64_t base_ = 0;
  uint64_t reads_ = 0;
  uint64_t max_reads_ = kMaxNodes;
  std::set<uint64_t> groups_, nodes_, headers_;
};

StatusOr<H5Id> OpenMat73(const std::string& path, const MatioCall& call) {
  std::error_code ec;
  const uint64_t file_size = std::filesystem::file_size(path, ec);
  // A truncated file is usually refused by HDF5 on opening, with its own message ("truncated
  // file: eof = ..."); that goes first. HDF5 does not always refuse one, so the walk runs then
  // too, its reads bounded by the file.
  std::optional<H5MetadataCheck> check;
  if (!ec) check.emplace(path, file_size);
  const bool walk_first = check && !check->IsTruncated();
  if (walk_first) HS_RETURN_IF_ERROR(check->Run());
  // HDF5 finds the superblock after MATLAB's 512-byte user block by itself.
  H5Id file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), &H5Fclose);
  if (!file.valid()) {
    return MatioFailure(StatusCode::kCorruption, Where{path}, "cannot open (truncated or corrupt?)",
                        call);
  }
  if (check && !walk_first) HS_RETURN_IF_ERROR(check->Run());
  return file;
}

// A string attribute, or nullopt when absent.
// An attribute read from the file by H5MetadataCheck, not by HDF5: HDF5 1.10 decodes attribute
// messages past their end on damaged input (fuzz_nyu_mat73, under H5Aexists, again and again).
// `*readable` false: the object or attribute is one for HDF5 to read.
StatusOr<std::optional<H5MetadataCheck::AttributeValue>> OwnAttribute(hid_t object,
                                                                       const char* name,
                                                                       const Where& where,
                                                                       bool* readable) {
  *readable = false;
  H5O_info_t info;
  if (H5Oget_info2(object, &info, H5O_INFO_BASIC) < 0 || info.addr == HADDR_UNDEF)
    return std::optional<H5MetadataCheck::AttributeValue>();
  const std::string path(where.path);
  std::error_code ec;
  const uint64_t file_size = std::filesystem::file_size(path, ec);
  if (ec) return std::optional<H5MetadataCheck::AttributeValue>();
  return H5MetadataCheck(path, file_size).FindAttribute(info.addr, name, readable);
}

StatusOr<std::optional<std::string>> ReadStringAttribute(hid_t object, const char* name,
                                                         const Where& where,
                                                         const MatioCall& call) {
  bool readable = false;
  HS_ASSIGN_OR_RETURN(auto own, OwnAttribute(object, name, where, &readable));
  if (readable) {
    if (!own) return std::optional<std::string>();
    if (own->type_class != 3)
      return Error(StatusCode::kInvalidArgument, where,
                   std::string("attribute ") + name + " is not a fixed-length string");
    std::string value = own->bytes;
    value.resize(std::strlen(value.c_str()));
    return std::optional<std::string>(std::move(value));
  }
  const htri_t exists = H5Aexists(object, name);
  if (exists < 0)
    return MatioFailure(StatusCode::kCorruption, where, "cannot read attributes", call);
  if (exists == 0) return std::optional<std::string>();
  H5Id attr(H5Aopen(object, name, H5P_DEFAULT), &H5Aclose);
  H5Id type(attr.valid() ? H5Aget_type(attr.get()) : -1, &H5Tclose);
  if (!type.valid() || H5Tget_class(type.get()) != H5T_STRING || H5Tis_variable_str(type.get())) {
    return Error(StatusCode::kInvalidArgument, where,
                 std::string("attribute ") + name + " is not a fixed-length string");
  }
  const size_t size = H5Tget_size(type.get());
  std::string value(size + 1, '\0');
  H5Id memtype(H5Tcopy(H5T_C_S1), &H5Tclose);
  if (!memtype.valid() || H5Tset_size(memtype.get(), size + 1) < 0 ||
      H5Aread(attr.get(), memtype.get(), value.data()) < 0) {
    return MatioFailure(StatusCode::kCorruption, where,
                        std::string("cannot read attribute ") + name, call);
  }
  value.resize(std::strlen(value.c_str()));
  return std::optional<std::string>(std::move(value));
}

StatusOr<int> ReadIntAttribute(hid_t object, const char* name, int missing, const Where& where,
                               const MatioCall& call) {
  bool readable = false;
  HS_ASSIGN_OR_RETURN(auto own, OwnAttribute(object, name, where, &readable));
  if (readable) {
    if (!own) return missing;
    const uint64_t n = own->size;
    if (own->type_class != 0 || (n != 1 && n != 2 && n != 4 && n != 8) || own->bytes.size() < n)
      return Error(StatusCode::kInvalidArgument, where,
                   std::string("attribute ") + name + " is not an integer");
    uint64_t u = 0;
    for (uint64_t i = n; i-- > 0;) u = (u << 8) | static_cast<unsigned char>(own->bytes[i]);
    int64_t v = static_cast<int64_t>(u);
    if (own->is_signed && n < 8 && (u >> (8 * n - 1)) != 0) v = static_cast<int64_t>(u) - (int64_t{1} << (8 * n));
    if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max() ||
        (!own->is_signed && n == 8 && (u >> 63) != 0))
      return Error(StatusCode::kInvalidArgument, where,
                   std::string("attribute ") + name + " is out of range");
    return static_cast<int>(v);
  }
  const htri_t exists = H5Aexists(object, name);
  if (exists < 0)
    return MatioFailure(StatusCode::kCorruption, where, "cannot read attributes", call);
  if (exists == 0) return missing;
  H5Id attr(H5Aopen(object, name, H5P_DEFAULT), &H5Aclose);
  int value = 0;
  if (!attr.valid() || H5Aread(attr.get(), H5T_NATIVE_INT, &value) < 0) {
    return MatioFailure(StatusCode::kCorruption, where,
                        std::string("cannot read attribute ") + name, call);
  }
  return value;
}

// What a v7.3 object is, as MATLAB sees it.
struct H5Var {
  H5Id object;  // the dataset (or group)
  bool is_dataset = false;
  std::string class_name;  // MATLAB_class: "uint8", "single", "cell", "char", ...
  Dims dims;               // MATLAB order
  bool empty = false;      // MATLAB_empty: no data, `dims` came from the stored dimension vector
  H5T_class_t type_class = H5T_NO_CLASS;
  size_t type_size = 0;
  bool type_signed = false;
  // Frame arrays: what their first frame read learns of their storage (under the library mutex;
  // hence mutable), read once rather than per frame.
  struct Storage {
    hsize_t stored_bytes = 0;          // all chunks' (or the data's) stored bytes
    std::optional<ChunkIndex> chunks;  // chunked arrays whose B-tree is read here
  };
  mutable std::shared_ptr<const Storage> storage;
};

StatusOr<H5Var> DescribeH5(H5Id object, const Where& where, const MatioCall& call) {
  H5Var var;
  var.object = std::move(object);
  const hid_t id = var.object.get();
  HS_ASSIGN_OR_RETURN(std::optional<std::string> cls,
                      ReadStringAttribute(id, "MATLAB_class", where, call));
  var.class_name = cls.value_or("");
  var.is_dataset = H5Iget_type(id) == H5I_DATASET;
  if (!var.is_dataset) return var;

  H5Id space(H5Dget_space(id), &H5Sclose);
  const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  if (rank < 0 || static_cast<size_t>(rank) > kMaxRank) {
    return MatioFailure(StatusCode::kCorruption, where, "bad dataspace", call);
  }
  std::vector<hsize_t> h5_dims(static_cast<size_t>(rank));
  if (rank > 0 && H5Sget_simple_extent_dims(space.get(), h5_dims.data(), nullptr) < 0) {
    return MatioFailure(StatusCode::kCorruption, where, "bad dataspace", call);
  }
  var.dims.assign(h5_dims.rbegin(), h5_dims.rend());

  H5Id type(H5Dget_type(id), &H5Tclose);
  if (!type.valid()) return MatioFailure(StatusCode::kCorruption, where, "bad datatype", call);
  var.type_class = H5Tget_class(type.get());
  var.type_size = H5Tget_size(type.get());
  var.type_signed = var.type_class == H5T_INTEGER && H5Tget_sign(type.get()) == H5T_SGN_2;

  HS_ASSIGN_OR_RETURN(const int empty, ReadIntAttribute(id, "MATLAB_empty", 0, where, call));
  if (empty != 0) {
    var.empty = true;
    // The data of an empty array is its dimension vector, one entry per dimension.
    const size_t rank_stored = NumElements(var.dims);
    if (rank_stored > kMaxRank) return TooLarge(rank_stored, kMaxRank, "dimensions", where);
    std::vector<unsigned long long> stored(rank_stored);
    if (!stored.empty() &&
        H5Dread(id, H5T_NATIVE_ULLONG, H5S_ALL, H5S_ALL, H5P_DEFAULT, stored.data()) < 0) {
      return MatioFailure(StatusCode::kCorruption, where, "cannot read empty array's shape", call);
    }
    var.dims.assign(stored.begin(), stored.end());
  }
  return var;
}

StatusOr<H5Var> OpenH5Var(hid_t file, const Where& where, const MatioCall& call) {
  const std::string name(where.variable);
  const htri_t exists = H5Lexists(file, name.c_str(), H5P_DEFAULT);
  if (exists < 0) return MatioFailure(StatusCode::kCorruption, where, "cannot look up", call);
  if (exists == 0) return Error(StatusCode::kNotFound, where, "missing");
  H5Id object(H5Oopen(file, name.c_str(), H5P_DEFAULT), &H5Oclose);
  if (!object.valid()) return MatioFailure(StatusCode::kCorruption, where, "cannot open", call);
  return DescribeH5(std::move(object), where, call);
}

// The MATLAB class must be `class_name`, stored as HDF5 numbers of that kind and size.
Status CheckH5Numeric(const H5Var& var, std::string_view class_name, H5T_class_t type_class,
                      size_t type_size, bool type_signed, std::string_view expected_text,
                      const Where& where) {
  if (!var.is_dataset || var.class_name != class_name || var.type_class == H5T_COMPOUND) {
    std::string got = var.class_name.empty() ? "unknown (no MATLAB_class)" : var.class_name;
    if (var.type_class == H5T_COMPOUND) got = "complex " + got;
    return ClassError(got, expected_text, where);
  }
  if (var.empty) return Status::OK();  // the shape check reports it
  if (var.type_class != type_class || var.type_size != type_size ||
      (type_class == H5T_INTEGER && var.type_signed != type_signed)) {
    return Error(StatusCode::kInvalidArgument, where,
                 "class " + var.class_name + " stored as an HDF5 type of " +
                     std::to_string(var.type_size) + " bytes of another kind");
  }
  return Status::OK();
}

// MATLAB classes a real numeric vector may have in v7.3.
bool IsNumericClass(std::string_view name) {
  for (std::string_view c : {"double", "single", "int8", "uint8", "int16", "uint16", "int32",
                             "uint32", "int64", "uint64"}) {
    if (name == c) return true;
  }
  return false;
}

// Before HDF5 reads a whole small dataset (a char element, accelData, a cell's references): its
// stored bytes must be what its shape and type need when it is unchunked, and inside the file
// where it is contiguous (HDF5 1.10 read a damaged contiguous char element from a null buffer:
// fuzz_nyu_mat73, SEGV in H5VM_memcpyvv under H5D__contig_read); a chunked one must not claim
// more bytes than the file holds. `at` prefixes the message (an element's place, or "").
Status CheckWholeRead(const H5Var& var, uint64_t elements, const Where& where,
                      const std::string& at, const MatioCall& call) {
  const hid_t id = var.object.get();
  H5Id plist(H5Dget_create_plist(id), &H5Pclose);
  H5Id type(H5Dget_type(id), &H5Tclose);
  if (!plist.valid() || !type.valid())
    return MatioFailure(StatusCode::kCorruption, where, at + "cannot read the layout", call);
  hsize_t file_size = 0;
  {
    H5Id file(H5Iget_file_id(id), &H5Fclose);
    if (!file.valid() || H5Fget_filesize(file.get(), &file_size) < 0)
      return MatioFailure(StatusCode::kCorruption, where, at + "cannot get the file size", call);
  }
  const H5D_layout_t layout = H5Pget_layout(plist.get());
  const hsize_t stored = H5Dget_storage_size(id);
  const uint64_t size = H5Tget_size(type.get());
  const uint64_t needed = size != 0 && elements > UINT64_MAX / size ? 0 : elements * size;
  if (stored > file_size)
    return Error(StatusCode::kCorruption, where,
                 at + "claims " + std::to_string(stored) + " bytes of data in a file of " +
                     std::to_string(file_size) + " (corrupt?)");
  if (layout == H5D_COMPACT || layout == H5D_CONTIGUOUS) {
    if (needed == 0 || stored != needed)
      return Error(StatusCode::kCorruption, where,
                   at + (layout == H5D_COMPACT ? "compact" : "contiguous") + " data of " +
                       std::to_string(stored) + " bytes, its shape needs " +
                       std::to_string(needed) + " (corrupt?)");
    if (layout == H5D_CONTIGUOUS) {
      const haddr_t offset = H5Dget_offset(id);
      if (offset == HADDR_UNDEF || offset > file_size || stored > file_size - offset)
        return Error(StatusCode::kCorruption, where,
                     at + "data outside the file (at " +
                         (offset == HADDR_UNDEF ? std::string("no address")
                                                : "byte " + std::to_string(offset)) +
                         ", " + std::to_string(stored) + " bytes; corrupt?)");
    }
  } else if (layout != H5D_CHUNKED) {
    return Error(StatusCode::kCorruption, where, at + "data of no known layout");
  }
  return Status::OK();
}

StatusOr<std::vector<double>> ReadH5Doubles(const H5Var& var, const Where& where,
                                            const MatioCall& call) {
  if (!var.is_dataset || !IsNumericClass(var.class_name) ||
      (var.type_class != H5T_INTEGER && var.type_class != H5T_FLOAT)) {
    return ClassError(var.class_name.empty() ? "unknown" : var.class_name, "a real numeric class",
                      where);
  }
  if (!IsVector(var.dims)) return ShapeError(var.dims, "a 1xN or Nx1 vector", where);
  const size_t n = var.empty ? 0 : NumElements(var.dims);
  if (n > kMaxVectorElements) return TooLarge(n, kMaxVectorElements, "elements", where);
  if (n > 0) HS_RETURN_IF_ERROR(CheckWholeRead(var, n, where, "", call));
  std::vector<double> out(n);
  if (!out.empty() &&
      H5Dread(var.object.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) {
    return MatioFailure(StatusCode::kCorruption, where, "cannot read data", call);
  }
  return out;
}

StatusOr<std::string> ReadH5CharElement(const H5Var& var, const Where& where, size_t element,
                                        const MatioCall& call) {
  const std::string at = ElementPrefix(element);
  if (!var.is_dataset || var.class_name != "char") {
    return Error(
        StatusCode::kInvalidArgument, where,
        at + "class " + (var.class_name.empty() ? "unknown" : var.class_name) + ", expected char");
  }
  const size_t n = var.empty ? 0 : NumElements(var.dims);
  if (n == 0) return std::string();
  if (n > kMaxStringChars) return TooLarge(n, kMaxStringChars, at + "chars", where);
  if (!IsVector(var.dims)) {
    return Error(StatusCode::kInvalidArgument, where,
                 at + "char array " + ShapeString(var.dims) + ", expected a row vector");
  }
  if (var.type_class != H5T_INTEGER) {
    return Error(StatusCode::kInvalidArgument, where, at + "char stored as non-integers");
  }
  HS_RETURN_IF_ERROR(CheckWholeRead(var, n, where, at, call));
  const hid_t id = var.object.get();
  herr_t rc = -1;
  std::string out;
  if (var.type_size == 1) {
    out.resize(n);
    rc = H5Dread(id, H5T_NATIVE_UCHAR, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data());
  } else if (var.type_size == 2) {
    std::vector<uint16_t> units(n);
    rc = H5Dread(id, H5T_NATIVE_USHORT, H5S_ALL, H5S_ALL, H5P_DEFAULT, units.data());
    out = Utf16ToUtf8(units.data(), n);
  } else if (var.type_size == 4) {
    std::vector<uint32_t> cps(n);
    rc = H5Dread(id, H5T_NATIVE_UINT, H5S_ALL, H5S_ALL, H5P_DEFAULT, cps.data());
    out = Utf32ToUtf8(cps.data(), n);
  } else {
    return Error(StatusCode::kInvalidArgument, where, at + "char data of unsupported encoding");
  }
  if (rc < 0) return MatioFailure(StatusCode::kCorruption, where, at + "cannot read chars", call);
  return out;
}

StatusOr<std::vector<std::string>> ReadH5CellStrings(const H5Var& cell, const Where& where,
                                                     const MatioCall& call) {
  if (!cell.is_dataset || cell.class_name != "cell") {
    return ClassError(cell.class_name.empty() ? "unknown" : cell.class_name, "cell", where);
  }
  if (!IsVector(cell.dims)) return ShapeError(cell.dims, "a 1xN or Nx1 cell array", where);
  const size_t n = cell.empty ? 0 : NumElements(cell.dims);
  if (n > kMaxCellElements) return TooLarge(n, kMaxCellElements, "cells", where);
  if (n > 0 && cell.type_class != H5T_REFERENCE) {
    return Error(StatusCode::kInvalidArgument, where, "cell stored without object references");
  }
  if (n > 0) HS_RETURN_IF_ERROR(CheckWholeRead(cell, n, where, "", call));
  std::vector<hobj_ref_t> refs(n);
  if (n > 0 &&
      H5Dread(cell.object.get(), H5T_STD_REF_OBJ, H5S_ALL, H5S_ALL, H5P_DEFAULT, refs.data()) < 0) {
    return MatioFailure(StatusCode::kCorruption, where, "cannot read cell references", call);
  }
  // An object reference is the object's file address. A failed dereference of a corrupt one is
  // reported cleanly but can leave HDF5 1.10's metadata cache unable to shut down quietly (it
  // prints "infinite loop closing library" at exit), so addresses outside the file are refused
  // before HDF5 sees them. A corrupt address inside the file can still do it.
  hsize_t file_size = 0;
  {
    H5Id file(n > 0 ? H5Iget_file_id(cell.object.get()) : -1, &H5Fclose);
    if (n > 0 && (!file.valid() || H5Fget_filesize(file.get(), &file_size) < 0)) {
      return MatioFailure(StatusCode::kCorruption, where, "cannot get the file size", call);
    }
  }
  // The referenced objects' headers are checked as the groups' are (H5MetadataCheck): a
  // reference may point at an object no group lists.
  if (n > 0) {
    const std::string path(where.path);
    HS_RETURN_IF_ERROR(
        H5MetadataCheck(path, file_size).RunAt(std::vector<uint64_t>(refs.begin(), refs.end())));
  }
  std::vector<std::string> out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    if (refs[i] == 0 || refs[i] >= file_size) {
      return Error(StatusCode::kCorruption, where, ElementPrefix(i) + "dangling reference");
    }
    H5Id element(H5Rdereference2(cell.object.get(), H5P_DEFAULT, H5R_OBJECT, &refs[i]), &H5Oclose);
    if (!element.valid()) {
      return MatioFailure(StatusCode::kCorruption, where, ElementPrefix(i) + "dangling reference",
                          call);
    }
    HS_ASSIGN_OR_RETURN(H5Var var, DescribeH5(std::move(element), where, call));
    HS_ASSIGN_OR_RETURN(std::string s, ReadH5CharElement(var, where, i, call));
    out.push_back(std::move(s));
  }
  return out;
}

// One frame of an H x W (x C) x N dataset, as MATLAB column-major (y fastest) into `out`.
// Reads the slab [start, start + count) (HDF5's dimension order) of a chunked array whose chunks
// each hold one frame (one along the frame dimension, HDF5's first), chunk by chunk: the raw
// chunk (its place from the array's chunk index, `var.storage`, else from HDF5's lookup; its
// bytes read here), inflated when deflated, its decoded size checked against its shape, its part
// of the slab copied out. HDF5's own chunk path does not check that a chunk decodes to its shape
// and reads past the decoded end when it is shorter (fuzz_nyu_mat73). Returns false, having read
// nothing that counts, when the array is outside what this handles (other filters, chunks
// spanning frames or of over 64 MiB; the caller has checked that the stored type is the one
// read): HDF5 then reads it. A chunk without storage (never written) is Corruption.
StatusOr<bool> ReadChunkedSlab(const H5Var& var, hid_t plist, hid_t type,
                               const std::vector<hsize_t>& start,
                               const std::vector<hsize_t>& count, void* out, uint64_t file_size,
                               NyuMatReader::ReadStats* stats, const Where& where,
                               const MatioCall& call) {
  constexpr uint64_t kMaxChunkBytes = uint64_t{64} << 20;
  const hid_t id = var.object.get();
  const size_t rank = start.size();
  if (rank == 0) return false;
  const int filters = H5Pget_nfilters(plist);
  bool deflate = false;
  if (filters == 1) {
    unsigned flags = 0;
    size_t values = 0;
    unsigned config = 0;
    if (H5Pget_filter2(plist, 0, &flags, &values, nullptr, 0, nullptr, &config) !=
        H5Z_FILTER_DEFLATE)
      return false;
    deflate = true;
  } else if (filters != 0) {
    return false;
  }
  std::vector<hsize_t> chunk(rank), dims(rank);
  if (H5Pget_chunk(plist, static_cast<int>(rank), chunk.data()) != static_cast<int>(rank))
    return false;
  for (size_t k = 0; k < rank; ++k) dims[k] = var.dims[rank - 1 - k];
  if (chunk[0] != 1 || count[0] != 1) return false;
  const size_t element = H5Tget_size(type);
  uint64_t chunk_bytes = element;
  for (size_t k = 0; k < rank; ++k) {
    if (chunk[k] == 0 || dims[k] == 0) return false;
    chunk_bytes *= chunk[k];
    if (chunk_bytes > kMaxChunkBytes) return false;
  }
  // Strides (in elements) of a chunk and of the slab, the last dimension fastest.
  std::vector<uint64_t> chunk_stride(rank, 1), out_stride(rank, 1);
  for (size_t k = rank - 1; k-- > 0;) {
    chunk_stride[k] = chunk_stride[k + 1] * chunk[k + 1];
    out_stride[k] = out_stride[k + 1] * count[k + 1];
  }
  std::vector<hsize_t> first(rank), last(rank), at(rank);
  for (size_t k = 0; k < rank; ++k) {
    first[k] = start[k] / chunk[k];
    last[k] = (start[k] + count[k] - 1) / chunk[k];
  }
  // Addresses count from the user block's end (MATLAB's is 512 bytes).
  hsize_t base = 0;
  {
    H5Id file(H5Iget_file_id(id), &H5Fclose);
    H5Id create(file.valid() ? H5Fget_create_plist(file.get()) : -1, &H5Pclose);
    if (!create.valid() || H5Pget_userblock(create.get(), &base) < 0) return false;
  }
  std::ifstream in(std::string(where.path), std::ios::binary);
  if (!in) return false;
  std::string raw, decoded(deflate ? chunk_bytes : 0, '\0');
  char* const dst = static_cast<char*>(out);
  at = first;
  for (;;) {
    std::vector<hsize_t> origin(rank);
    for (size_t k = 0; k < rank; ++k) origin[k] = at[k] * chunk[k];
    // The chunk's place and size from HDF5's index; its bytes read here (HDF5's own direct
    // read wrote more bytes than the size it reported for a damaged index: fuzz_nyu_mat73).
    unsigned mask = 0;
    haddr_t address = HADDR_UNDEF;
    hsize_t stored = 0;
    const ChunkIndex* index = var.storage && var.storage->chunks ? &*var.storage->chunks : nullptr;
    if (index != nullptr) {
      const ChunkIndex::Entry& entry = index->At(at);
      if (entry.address != ChunkIndex::kAbsent) {
        address = entry.address;
        stored = entry.size;
        mask = entry.mask;
      }
    } else {
      // HDF5's own lookup walks the chunk index from its start: O(chunks before this one).
      ++stats->hdf5_lookups;
      if (H5Dget_chunk_info_by_coord(id, origin.data(), &mask, &address, &stored) < 0)
        return MatioFailure(StatusCode::kCorruption, where, "cannot find a chunk", call);
    }
    ++stats->chunks;
    // A chunk never written would read as the fill value; a frame's data is all written (and
    // HDF5's fill path overran its buffer on a damaged fill message: fuzz_nyu_mat73).
    if (address == HADDR_UNDEF || stored == 0)
      return Error(StatusCode::kCorruption, where,
                   "part of the frame was never written (a chunk without storage)");
    if (address > file_size || base > file_size - address ||
        stored > file_size - address - base) {
      return Error(StatusCode::kCorruption, where,
                   "a chunk of " + std::to_string(stored) + " bytes at byte " +
                       std::to_string(base + address) + " runs past the end of the file (" +
                       std::to_string(file_size) + " bytes)");
    }
    raw.resize(stored);
    in.clear();
    in.seekg(static_cast<std::streamoff>(base + address));
    in.read(raw.data(), static_cast<std::streamsize>(stored));
    if (in.gcount() != static_cast<std::streamsize>(stored))
      return Error(StatusCode::kCorruption, where, "cannot read a chunk's bytes");
    const char* data = raw.data();
    if (deflate && (mask & 1u) == 0) {
      uLongf length = static_cast<uLongf>(chunk_bytes);
      const int rc = uncompress(reinterpret_cast<Bytef*>(decoded.data()), &length,
                                reinterpret_cast<const Bytef*>(raw.data()), raw.size());
      if (rc != Z_OK || length != chunk_bytes) {
        return Error(StatusCode::kCorruption, where,
                     "a chunk of " + std::to_string(chunk_bytes) + " bytes does not inflate to " +
                         "its shape (zlib: " + (rc == Z_OK ? "ends after " + std::to_string(length) + " bytes"
                                                   : std::string(zError(rc))) + ")");
      }
      data = decoded.data();
    } else if (raw.size() != chunk_bytes) {
      return Error(StatusCode::kCorruption, where,
                   "a chunk of " + std::to_string(raw.size()) + " bytes, its shape needs " +
                       std::to_string(chunk_bytes));
    }
    // Copy the chunk's part of the slab, a run along the last dimension at a time.
    std::vector<hsize_t> lo(rank), hi(rank), i(rank);
    for (size_t k = 0; k < rank; ++k) {
      lo[k] = std::max(start[k], origin[k]);
      hi[k] = std::min({start[k] + count[k], origin[k] + chunk[k], dims[k]});
    }
    i = lo;
    const size_t run = (hi[rank - 1] - lo[rank - 1]) * element;
    for (;;) {
      uint64_t from = 0, to = 0;
      for (size_t k = 0; k < rank; ++k) {
        from += (i[k] - origin[k]) * chunk_stride[k];
        to += (i[k] - start[k]) * out_stride[k];
      }
      std::memcpy(dst + to * element, data + from * element, run);
      size_t k = rank - 1;
      while (k-- > 0 && ++i[k] == hi[k]) i[k] = lo[k];
      if (k == static_cast<size_t>(-1)) break;
    }
    size_t k = rank;
    while (k-- > 0 && ++at[k] > last[k]) at[k] = first[k];
    if (k == static_cast<size_t>(-1)) break;
  }
  return true;
}

// What a frame array's storage is, learnt by its first frame read and kept in `var.storage`:
// its stored bytes and, for chunked arrays in the layout MATLAB and matio write, its chunk index
// read in one pass (H5MetadataCheck::ReadChunkIndex). Other layouts keep HDF5's per-chunk lookup.
Status LearnStorage(const H5Var& var, H5D_layout_t layout, hid_t plist, uint64_t file_size,
                    NyuMatReader::ReadStats* stats, const Where& where) {
  if (var.storage) return Status::OK();
  auto storage = std::make_shared<H5Var::Storage>();
  const hid_t id = var.object.get();
  const size_t rank = var.dims.size();
  H5O_info_t info;
  if (layout == H5D_CHUNKED && rank > 0 && H5Oget_info2(id, &info, H5O_INFO_BASIC) >= 0 &&
      info.addr != HADDR_UNDEF) {
    std::vector<hsize_t> chunk(rank), dims(rank);
    if (H5Pget_chunk(plist, static_cast<int>(rank), chunk.data()) == static_cast<int>(rank)) {
      for (size_t k = 0; k < rank; ++k) dims[k] = var.dims[rank - 1 - k];
      HS_ASSIGN_OR_RETURN(storage->chunks, H5MetadataCheck(std::string(where.path), file_size)
                                               .ReadChunkIndex(info.addr, dims, chunk, where));
    }
  }
  if (storage->chunks) {
    storage->stored_bytes = storage->chunks->stored_bytes;
    stats->index_nodes += storage->chunks->nodes_read;
  } else {
    storage->stored_bytes = H5Dget_storage_size(id);  // a walk of HDF5's whole chunk index
  }
  var.storage = std::move(storage);
  return Status::OK();
}

Status ReadH5FrameSlab(const H5Var& var, size_t frame_dim, int index, hid_t memtype, void* out,
                       NyuMatReader::ReadStats* stats, const Where& where,
                       const MatioCall& call) {
  const size_t rank = var.dims.size();
  std::vector<hsize_t> start(rank), count(rank);
  for (size_t k = 0; k < rank; ++k) {
    const size_t h5 = rank - 1 - k;  // HDF5 dimensions are MATLAB's reversed
    start[h5] = k == frame_dim ? static_cast<hsize_t>(index) : 0;
    count[h5] = k == frame_dim ? 1 : var.dims[k];
  }
  std::error_code size_error;
  const uintmax_t file_size = std::filesystem::file_size(std::string(where.path), size_error);
  {
    H5Id plist(H5Dget_create_plist(var.object.get()), &H5Pclose);
    H5Id type(H5Dget_type(var.object.get()), &H5Tclose);
    // Frames are stored as the machine's own (little-endian) types, as MATLAB and matio write
    // them on x86: no conversion, whose path in HDF5 overran its buffers on damaged datatypes
    // (fuzz_nyu_mat73, under H5D__scatgath_read).
    if (!type.valid() || H5Tequal(type.get(), memtype) <= 0)
      return Error(StatusCode::kInvalidArgument, where,
                   "stored as a type other than the little-endian one its class names "
                   "(byte-swapped or damaged datatype)");
    const H5D_layout_t layout = plist.valid() ? H5Pget_layout(plist.get()) : H5D_LAYOUT_ERROR;
    if (layout == H5D_CHUNKED) {
      // A chunk larger than the array and than any chunk a writer picks (MATLAB's are within
      // the array; h5py's under 1 MiB): HDF5 1.10 reads a chunk that decodes to fewer bytes than
      // its shape past the decoded end (fuzz_nyu_mat73: SEGV under H5D__select_read).
      constexpr uint64_t kMaxChunkBytes = uint64_t{4} << 20;
      const int rank_h5 = static_cast<int>(rank);
      std::vector<hsize_t> chunk(rank);
      if (H5Pget_chunk(plist.get(), rank_h5, chunk.data()) != rank_h5)
        return MatioFailure(StatusCode::kCorruption, where, "cannot read the chunk shape", call);
      const uint64_t type_size = type.valid() ? H5Tget_size(type.get()) : 0;
      long double chunk_bytes = static_cast<long double>(type_size), array_bytes = chunk_bytes;
      for (size_t k = 0; k < rank; ++k) {
        chunk_bytes *= static_cast<long double>(chunk[k]);
        array_bytes *= static_cast<long double>(var.dims[rank - 1 - k]);
      }
      if (chunk_bytes > std::max<long double>(array_bytes, kMaxChunkBytes))
        return Error(StatusCode::kCorruption, where,
                     "chunks of " + std::to_string(static_cast<uint64_t>(chunk_bytes)) +
                         " bytes for an array of " +
                         std::to_string(static_cast<uint64_t>(array_bytes)) + " (corrupt?)");
    }
    if (!size_error && plist.valid())
      HS_RETURN_IF_ERROR(LearnStorage(var, layout, plist.get(), file_size, stats, where));
    // A frame array stored in more bytes than the file holds is a damaged chunk index (HDF5
    // would then read past buffers of its own).
    const hsize_t stored =
        var.storage ? var.storage->stored_bytes : H5Dget_storage_size(var.object.get());
    if (!size_error && stored > file_size) {
      return Error(StatusCode::kCorruption, where,
                   "the index claims " + std::to_string(stored) + " bytes of data in a file of " +
                       std::to_string(file_size) + " (corrupt?)");
    }
    // Unchunked (contiguous or compact) data must be stored in exactly its elements' bytes:
    // HDF5 1.10 reads a compact array's elements from its message without checking that the
    // message holds them all (fuzz_nyu_mat73: SEGV under H5D__select_read).
    if (layout == H5D_COMPACT || layout == H5D_CONTIGUOUS) {
      uint64_t elements = type.valid() ? H5Tget_size(type.get()) : 0;
      for (size_t d : var.dims) elements = d != 0 && elements > UINT64_MAX / d ? 0 : elements * d;
      if (elements == 0 || stored != elements) {
        return Error(StatusCode::kCorruption, where,
                     std::string(layout == H5D_COMPACT ? "compact" : "contiguous") +
                         " data of " + std::to_string(stored) + " bytes, its shape needs " +
                         std::to_string(elements) + " (corrupt?)");
      }
    }
    if (layout == H5D_CHUNKED && !size_error && plist.valid() && type.valid()) {
      HS_ASSIGN_OR_RETURN(const bool read, ReadChunkedSlab(var, plist.get(), type.get(), start,
                                                           count, out, file_size, stats, where,
                                                           call));
      if (read) return Status::OK();
    }
  }
  H5Id file_space(H5Dget_space(var.object.get()), &H5Sclose);
  H5Id memory_space(H5Screate_simple(static_cast<int>(rank), count.data(), nullptr), &H5Sclose);
  if (!file_space.valid() || !memory_space.valid() ||
      H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(),
                          nullptr) < 0 ||
      H5Dread(var.object.get(), memtype, memory_space.get(), file_space.get(), H5P_DEFAULT, out) <
          0) {
    return MatioFailure(StatusCode::kCorruption, where, "cannot read frame", call);
  }
  return Status::OK();
}

// ---------------------------------------------------------------------------------------------
// Frame checks, shared by reader and writer so that anything written is readable.

Status CheckDepthValues(const std::vector<float>& depth, int width, const Where& where) {
  for (size_t i = 0; i < depth.size(); ++i) {
    const float d = depth[i];
    if (std::isfinite(d) && d >= 0.0f) continue;
    const size_t w = static_cast<size_t>(width);
    const std::string at = " at (x=" + std::to_string(i % w) + ", y=" + std::to_string(i / w) + ")";
    if (std::isnan(d)) return Error(StatusCode::kCorruption, where, "NaN depth" + at);
    char value[32];
    std::snprintf(value, sizeof(value), "%g", static_cast<double>(d));
    return Error(StatusCode::kCorruption, where,
                 (d < 0.0f ? "negative depth " : "infinite depth ") + std::string(value) + at);
  }
  return Status::OK();
}

Status CheckFrameValues(const NyuImage& frame, size_t num_names, std::string_view path, int index) {
  HS_RETURN_IF_ERROR(CheckDepthValues(frame.depth, frame.width, Where{path, kDepths, index}));
  HS_RETURN_IF_ERROR(
      CheckDepthValues(frame.raw_depth, frame.width, Where{path, kRawDepths, index}));
  const size_t w = static_cast<size_t>(frame.width);
  for (size_t i = 0; i < frame.labels.size(); ++i) {
    if (frame.labels[i] <= num_names) continue;
    return Error(StatusCode::kCorruption, Where{path, kLabels, index},
                 "label " + std::to_string(frame.labels[i]) + " > " + std::to_string(num_names) +
                     " names at (x=" + std::to_string(i % w) + ", y=" + std::to_string(i / w) +
                     ")");
  }
  return Status::OK();
}

// Column-major H x W (x C) slab <-> row-major [y][x](c).
template <typename T>
void ColumnMajorToRowMajor(const T* in, int width, int height, int channels, T* out) {
  const size_t plane = static_cast<size_t>(width) * height;
  for (int c = 0; c < channels; ++c) {
    for (int x = 0; x < width; ++x) {
      const T* column = in + c * plane + static_cast<size_t>(x) * height;
      T* dst = out + static_cast<size_t>(x) * channels + c;
      for (int y = 0; y < height; ++y) dst[static_cast<size_t>(y) * width * channels] = column[y];
    }
  }
}

template <typename T>
void RowMajorToColumnMajor(const T* in, int width, int height, int channels, T* out) {
  const size_t plane = static_cast<size_t>(width) * height;
  for (int c = 0; c < channels; ++c) {
    for (int x = 0; x < width; ++x) {
      T* column = out + c * plane + static_cast<size_t>(x) * height;
      const T* src = in + static_cast<size_t>(x) * channels + c;
      for (int y = 0; y < height; ++y) column[y] = src[static_cast<size_t>(y) * width * channels];
    }
  }
}

}  // namespace

void SetMatioLogHook(MatioLogHook hook) { g_log_hook.store(hook); }

void NyuImage::Resize(int w, int h) {
  width = w;
  height = h;
  const size_t n = static_cast<size_t>(std::max(w, 0)) * static_cast<size_t>(std::max(h, 0));
  rgb.resize(n * 3);
  depth.resize(n);
  raw_depth.resize(n);
  labels.resize(n);
  instances.resize(n);
}

// =============================================================================================
// NyuMatReader

struct NyuMatReader::State {
  std::string path;
  int num_frames = 0;
  int width = 0;
  int height = 0;
  std::vector<std::string> names;
  std::vector<std::string> scenes;
  std::vector<std::string> scene_types;
  std::vector<std::array<float, 4>> accel;

  H5Id file;
  H5Var images, depths, raw_depths, labels, instances;

  mutable NyuMatReader::ReadStats stats;  // under the library mutex

  // Column-major staging for one frame; only used under the library mutex, hence mutable.
  mutable std::vector<uint8_t> u8_scratch;
  mutable std::vector<float> f32_scratch;
  mutable std::vector<uint16_t> u16_scratch;

  ~State() {
    if (!file.valid()) return;
    MatioCall call;
    for (H5Var* var : {&images, &depths, &raw_depths, &labels, &instances}) var->object.Reset();
    file.Reset();
  }
};

NyuMatReader::NyuMatReader(std::unique_ptr<State> state) : state_(std::move(state)) {}
NyuMatReader::NyuMatReader(NyuMatReader&&) noexcept = default;
NyuMatReader& NyuMatReader::operator=(NyuMatReader&&) noexcept = default;
NyuMatReader::~NyuMatReader() = default;

const std::string& NyuMatReader::path() const { return state_->path; }
int NyuMatReader::num_frames() const { return state_->num_frames; }
int NyuMatReader::width() const { return state_->width; }
int NyuMatReader::height() const { return state_->height; }
const std::vector<std::string>& NyuMatReader::names() const { return state_->names; }
const std::vector<std::string>& NyuMatReader::scenes() const { return state_->scenes; }
const std::vector<std::string>& NyuMatReader::scene_types() const { return state_->scene_types; }

NyuMatReader::ReadStats NyuMatReader::read_stats() const {
  MatioCall call;
  return state_->stats;
}

StatusOr<NyuMatReader> NyuMatReader::Open(const std::string& path) {
  HS_ASSIGN_OR_RETURN(const MatVersion version, SniffMatVersion(path));
  if (version != MatVersion::kV73) {
    return Error(StatusCode::kInvalidArgument, Where{path},
                 "MAT v5 file; the NYU labeled layout is MATLAB v7.3 (HDF5)");
  }
  // On an early return `state` outlives `call`; ~State takes the lock again to release handles.
  auto state = std::make_unique<State>();
  state->path = path;
  {
    MatioCall call;
    HS_ASSIGN_OR_RETURN(state->file, OpenMat73(path, call));
    const hid_t file = state->file.get();

    // images fixes H, W and N for everything else.
    Where where{path, kImages};
    HS_ASSIGN_OR_RETURN(state->images, OpenH5Var(file, where, call));
    const H5Var& images = state->images;
    HS_RETURN_IF_ERROR(CheckH5Numeric(images, "uint8", H5T_INTEGER, 1, false, "uint8", where));
    const size_t h = Dim(images.dims, 0), w = Dim(images.dims, 1), n = Dim(images.dims, 3);
    if (images.empty || images.dims.size() < 3 || images.dims.size() > 4 ||
        Dim(images.dims, 2) != 3 || h == 0 || w == 0 || n == 0) {
      return ShapeError(images.dims, "HxWx3xN", where);
    }
    if (h > 65535 || w > 65535 || h * w > kMaxFramePixels) {
      return TooLarge(h * w, kMaxFramePixels, "pixels a frame", where);
    }
    if (n > kMaxFrames) return TooLarge(n, kMaxFrames, "frames", where);
    state->height = static_cast<int>(h);
    state->width = static_cast<int>(w);
    state->num_frames = static_cast<int>(n);
    const std::string hwn = ShapeString({h, w, n}) + " (HxWxN of 'images')";

    struct Plane {
      const char* name;
      H5Var* var;
      const char* class_name;
      H5T_class_t type_class;
      size_t type_size;
      const char* class_text;
    };
    for (const Plane& plane :
         {Plane{kDepths, &state->depths, "single", H5T_FLOAT, 4, "single (float32)"},
          Plane{kRawDepths, &state->raw_depths, "single", H5T_FLOAT, 4, "single (float32)"},
          Plane{kLabels, &state->labels, "uint16", H5T_INTEGER, 2, "uint16"},
          Plane{kInstances, &state->instances, "uint8", H5T_INTEGER, 1, "uint8"}}) {
      where.variable = plane.name;
      HS_ASSIGN_OR_RETURN(*plane.var, OpenH5Var(file, where, call));
      HS_RETURN_IF_ERROR(CheckH5Numeric(*plane.var, plane.class_name, plane.type_class,
                                        plane.type_size, false, plane.class_text, where));
      if (plane.var->empty || !HasShape(plane.var->dims, {h, w, n})) {
        return ShapeError(plane.var->dims, hwn, where);
      }
    }

    where.variable = kAccelData;
    {
      HS_ASSIGN_OR_RETURN(H5Var accel, OpenH5Var(file, where, call));
      HS_RETURN_IF_ERROR(
          CheckH5Numeric(accel, "single", H5T_FLOAT, 4, false, "single (float32)", where));
      if (accel.empty || !HasShape(accel.dims, {n, 4})) {
        return ShapeError(accel.dims, ShapeString({n, 4}) + " (N of 'images' x 4)", where);
      }
      // MATLAB's N x 4 is HDF5's 4 x N: row k holds component k of every frame.
      HS_RETURN_IF_ERROR(CheckWholeRead(accel, n * 4, where, "", call));
      std::vector<float> data(n * 4);
      if (H5Dread(accel.object.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                  data.data()) < 0) {
        return MatioFailure(StatusCode::kCorruption, where, "cannot read data", call);
      }
      state->accel.resize(n);
      for (size_t i = 0; i < n; ++i) {
        for (size_t k = 0; k < 4; ++k) state->accel[i][k] = data[i + n * k];
      }
    }

    struct Strings {
      const char* name;
      std::vector<std::string>* out;
      size_t expected;  // 0: any count
    };
    for (const Strings& strings :
         {Strings{kNames, &state->names, 0}, Strings{kScenes, &state->scenes, n},
          Strings{kSceneTypes, &state->scene_types, n}}) {
      where.variable = strings.name;
      HS_ASSIGN_OR_RETURN(H5Var cell, OpenH5Var(file, where, call));
      HS_ASSIGN_OR_RETURN(*strings.out, ReadH5CellStrings(cell, where, call));
      const size_t got = strings.out->size();
      if (strings.expected != 0 && got != strings.expected) {
        return Error(
            StatusCode::kInvalidArgument, where,
            std::to_string(got) + " strings, expected " + std::to_string(n) + " (N of 'images')");
      }
      if (strings.expected == 0 && (got == 0 || got > kMaxNames)) {
        return Error(StatusCode::kInvalidArgument, where,
                     std::to_string(got) + " names, expected 1.." + std::to_string(kMaxNames));
      }
    }
  }
  return NyuMatReader(std::move(state));
}

StatusOr<NyuImage> NyuMatReader::ReadFrame(int index) const {
  NyuImage frame;
  HS_RETURN_IF_ERROR(ReadFrameInto(index, &frame));
  return frame;
}

Status NyuMatReader::ReadFrameInto(int index, NyuImage* out) const {
  const State& s = *state_;
  if (index < 0 || index >= s.num_frames) {
    return Error(StatusCode::kInvalidArgument, Where{s.path},
                 "frame " + std::to_string(static_cast<long long>(index) + 1) +
                     " out of range 1.." + std::to_string(s.num_frames));
  }
  const int w = s.width, h = s.height;
  const size_t pixels = static_cast<size_t>(w) * h;
  out->Resize(w, h);
  out->scene = s.scenes[index];
  out->scene_type = s.scene_types[index];
  out->accel = s.accel[index];
  {
    MatioCall call;
    s.u8_scratch.resize(pixels * 3);
    s.f32_scratch.resize(pixels);
    s.u16_scratch.resize(pixels);

    // One array's slab of this frame (frame_dim: its frame dimension, MATLAB's order).
    const auto slab = [&](const H5Var& var, const char* name, size_t frame_dim, hid_t memtype,
                          void* scratch) {
      return ReadH5FrameSlab(var, frame_dim, index, memtype, scratch, &s.stats,
                             Where{s.path, name, index}, call);
    };
    HS_RETURN_IF_ERROR(slab(s.images, kImages, 3, H5T_NATIVE_UINT8, s.u8_scratch.data()));
    ColumnMajorToRowMajor(s.u8_scratch.data(), w, h, 3, out->rgb.data());
    HS_RETURN_IF_ERROR(slab(s.depths, kDepths, 2, H5T_NATIVE_FLOAT, s.f32_scratch.data()));
    ColumnMajorToRowMajor(s.f32_scratch.data(), w, h, 1, out->depth.data());
    HS_RETURN_IF_ERROR(slab(s.raw_depths, kRawDepths, 2, H5T_NATIVE_FLOAT, s.f32_scratch.data()));
    ColumnMajorToRowMajor(s.f32_scratch.data(), w, h, 1, out->raw_depth.data());
    HS_RETURN_IF_ERROR(slab(s.labels, kLabels, 2, H5T_NATIVE_UINT16, s.u16_scratch.data()));
    ColumnMajorToRowMajor(s.u16_scratch.data(), w, h, 1, out->labels.data());
    HS_RETURN_IF_ERROR(slab(s.instances, kInstances, 2, H5T_NATIVE_UINT8, s.u8_scratch.data()));
    ColumnMajorToRowMajor(s.u8_scratch.data(), w, h, 1, out->instances.data());
  }
  return CheckFrameValues(*out, s.names.size(), s.path, index);
}

// =============================================================================================
// NyuMatWriter

struct NyuMatWriter::State {
  std::string path;
  std::string partial_path;
  int width = 0;
  int height = 0;
  NyuMatWriterOptions options;
  std::vector<std::string> names;
  std::vector<std::string> scenes;
  std::vector<std::string> scene_types;
  std::vector<std::array<float, 4>> accel;
  int num_frames = 0;
  bool closed = false;
  // Set when an append failed half-way: the variables may now disagree on N, so the file is
  // abandoned rather than finished.
  bool broken = false;

  MatFile mat;
  std::vector<uint8_t> u8_scratch;
  std::vector<float> f32_scratch;
  std::vector<uint16_t> u16_scratch;

  ~State() {
    if (mat == nullptr) return;
    {
      MatioCall call;
      mat.reset();
    }
    std::error_code ec;
    std::filesystem::remove(partial_path, ec);
  }
};

NyuMatWriter::NyuMatWriter(std::unique_ptr<State> state) : state_(std::move(state)) {}
NyuMatWriter::NyuMatWriter(NyuMatWriter&&) noexcept = default;
NyuMatWriter& NyuMatWriter::operator=(NyuMatWriter&&) noexcept = default;
NyuMatWriter::~NyuMatWriter() = default;

int NyuMatWriter::num_frames() const { return state_->num_frames; }

StatusOr<NyuMatWriter> NyuMatWriter::Create(const std::string& path, int width, int height,
                                            std::vector<std::string> names,
                                            const NyuMatWriterOptions& options) {
  if (width <= 0 || height <= 0 || width > 65535 || height > 65535 ||
      static_cast<size_t>(width) * static_cast<size_t>(height) > kMaxFramePixels) {
    return Error(StatusCode::kInvalidArgument, Where{path},
                 "frame size " + std::to_string(width) + "x" + std::to_string(height) +
                     " out of range (sides up to 65535, at most " +
                     std::to_string(kMaxFramePixels) + " pixels)");
  }
  if (names.empty() || names.size() > kMaxNames) {
    return Error(StatusCode::kInvalidArgument, Where{path, kNames},
                 std::to_string(names.size()) + " names, expected 1.." + std::to_string(kMaxNames));
  }
  auto state = std::make_unique<State>();
  state->path = path;
  state->partial_path = PartialPath(path);
  state->width = width;
  state->height = height;
  state->options = options;
  state->names = std::move(names);
  {
    MatioCall call;
    state->mat.reset(Mat_CreateVer(state->partial_path.c_str(), nullptr, MAT_FT_MAT73));
    if (state->mat == nullptr) {
      return MatioFailure(StatusCode::kIOError, Where{state->partial_path},
                          "cannot create MAT v7.3 file", call);
    }
  }
  return NyuMatWriter(std::move(state));
}

namespace {

// Appends one frame of an H x W (x C) variable along its last MATLAB dimension. matio sizes the
// HDF5 chunks from this first slab (at most 4096 elements, power-of-two sides); there is no
// option to choose them.
Status AppendSlab(mat_t* mat, const char* name, matio_classes class_type, matio_types data_type,
                  std::initializer_list<size_t> frame_dims, void* data, matio_compression compress,
                  const Where& where, const MatioCall& call) {
  size_t dims[4];
  int rank = 0;
  for (size_t d : frame_dims) dims[rank++] = d;
  dims[rank++] = 1;
  MatVar var(Mat_VarCreate(name, class_type, data_type, rank, dims, data, MAT_F_DONT_COPY_DATA));
  if (var == nullptr) {
    return MatioFailure(StatusCode::kInternal, where, "cannot create variable", call);
  }
  const int rc = Mat_VarWriteAppend(mat, var.get(), compress, rank);
  if (rc != 0) return MatioFailure(StatusCode::kIOError, where, "cannot append frame", call, rc);
  return Status::OK();
}

Status CheckSize(size_t got, size_t expected, const char* field, const Where& where,
                 const std::string& shape) {
  if (got == expected) return Status::OK();
  return Error(StatusCode::kInvalidArgument, where,
               std::string(field) + " has " + std::to_string(got) + " values, expected " +
                   std::to_string(expected) + " (" + shape + ")");
}

// A 1 x n cell of char row vectors, written in one go.
Status WriteStringCell(mat_t* mat, const char* name, const std::vector<std::string>& strings,
                       const Where& where, const MatioCall& call) {
  size_t dims[2] = {1, strings.size()};
  MatVar cell(Mat_VarCreate(name, MAT_C_CELL, MAT_T_CELL, 2, dims, nullptr, 0));
  if (cell == nullptr || cell->data == nullptr) {
    return MatioFailure(StatusCode::kInternal, where, "cannot create cell", call);
  }
  for (size_t i = 0; i < strings.size(); ++i) {
    std::vector<uint16_t> units = Utf8ToUtf16(strings[i]);
    size_t char_dims[2] = {1, units.size()};
    // UTF-16 code units, as MATLAB itself stores char; matio copies the data (opt 0).
    matvar_t* chars = Mat_VarCreate(nullptr, MAT_C_CHAR, MAT_T_UINT16, 2, char_dims,
                                    units.empty() ? nullptr : units.data(), 0);
    if (chars == nullptr) {
      return MatioFailure(StatusCode::kInternal, where, "cannot create string", call);
    }
    Mat_VarSetCell(cell.get(), static_cast<int>(i), chars);
  }
  const int rc = Mat_VarWrite(mat, cell.get(), MAT_COMPRESSION_NONE);
  if (rc != 0) return MatioFailure(StatusCode::kIOError, where, "cannot write", call, rc);
  return Status::OK();
}

}  // namespace

Status NyuMatWriter::Append(const NyuImage& frame) {
  State& s = *state_;
  const int index = s.num_frames;
  const Where where{s.path, "", index};
  if (s.closed) return Error(StatusCode::kFailedPrecondition, Where{s.path}, "writer is closed");
  if (s.broken) {
    return Error(StatusCode::kFailedPrecondition, Where{s.path}, "an earlier append failed");
  }
  if (frame.width != s.width || frame.height != s.height) {
    return Error(StatusCode::kInvalidArgument, where,
                 "frame size " + std::to_string(frame.width) + "x" + std::to_string(frame.height) +
                     ", expected " + std::to_string(s.width) + "x" + std::to_string(s.height));
  }
  const int w = s.width, h = s.height;
  const size_t pixels = static_cast<size_t>(w) * h;
  const std::string wh = std::to_string(w) + "x" + std::to_string(h);
  HS_RETURN_IF_ERROR(CheckSize(frame.rgb.size(), pixels * 3, "rgb", where, wh + "x3"));
  HS_RETURN_IF_ERROR(CheckSize(frame.depth.size(), pixels, "depth", where, wh));
  HS_RETURN_IF_ERROR(CheckSize(frame.raw_depth.size(), pixels, "raw_depth", where, wh));
  HS_RETURN_IF_ERROR(CheckSize(frame.labels.size(), pixels, "labels", where, wh));
  HS_RETURN_IF_ERROR(CheckSize(frame.instances.size(), pixels, "instances", where, wh));
  if (s.options.check_values) {
    HS_RETURN_IF_ERROR(CheckFrameValues(frame, s.names.size(), s.path, index));
  }

  const matio_compression compress =
      s.options.compress ? MAT_COMPRESSION_ZLIB : MAT_COMPRESSION_NONE;
  const size_t hh = static_cast<size_t>(h), ww = static_cast<size_t>(w);
  s.broken = true;
  {
    MatioCall call;
    mat_t* mat = s.mat.get();
    s.u8_scratch.resize(pixels * 3);
    s.f32_scratch.resize(pixels);
    s.u16_scratch.resize(pixels);

    RowMajorToColumnMajor(frame.rgb.data(), w, h, 3, s.u8_scratch.data());
    HS_RETURN_IF_ERROR(AppendSlab(mat, kImages, MAT_C_UINT8, MAT_T_UINT8, {hh, ww, 3},
                                  s.u8_scratch.data(), compress, Where{s.path, kImages, index},
                                  call));
    RowMajorToColumnMajor(frame.depth.data(), w, h, 1, s.f32_scratch.data());
    HS_RETURN_IF_ERROR(AppendSlab(mat, kDepths, MAT_C_SINGLE, MAT_T_SINGLE, {hh, ww},
                                  s.f32_scratch.data(), compress, Where{s.path, kDepths, index},
                                  call));
    RowMajorToColumnMajor(frame.raw_depth.data(), w, h, 1, s.f32_scratch.data());
    HS_RETURN_IF_ERROR(AppendSlab(mat, kRawDepths, MAT_C_SINGLE, MAT_T_SINGLE, {hh, ww},
                                  s.f32_scratch.data(), compress, Where{s.path, kRawDepths, index},
                                  call));
    RowMajorToColumnMajor(frame.labels.data(), w, h, 1, s.u16_scratch.data());
    HS_RETURN_IF_ERROR(AppendSlab(mat, kLabels, MAT_C_UINT16, MAT_T_UINT16, {hh, ww},
                                  s.u16_scratch.data(), compress, Where{s.path, kLabels, index},
                                  call));
    RowMajorToColumnMajor(frame.instances.data(), w, h, 1, s.u8_scratch.data());
    HS_RETURN_IF_ERROR(AppendSlab(mat, kInstances, MAT_C_UINT8, MAT_T_UINT8, {hh, ww},
                                  s.u8_scratch.data(), compress, Where{s.path, kInstances, index},
                                  call));
  }
  s.broken = false;
  s.scenes.push_back(frame.scene);
  s.scene_types.push_back(frame.scene_type);
  s.accel.push_back(frame.accel);
  ++s.num_frames;
  return Status::OK();
}

Status NyuMatWriter::Close() {
  State& s = *state_;
  if (s.closed) return Error(StatusCode::kFailedPrecondition, Where{s.path}, "writer is closed");
  s.closed = true;
  if (s.broken) {
    return Error(StatusCode::kFailedPrecondition, Where{s.path}, "an earlier append failed");
  }
  if (s.num_frames == 0) {
    return Error(StatusCode::kFailedPrecondition, Where{s.path}, "no frames appended");
  }
  {
    MatioCall call;
    mat_t* mat = s.mat.get();
    const size_t n = static_cast<size_t>(s.num_frames);
    std::vector<float> accel(n * 4);
    for (size_t i = 0; i < n; ++i) {
      for (size_t k = 0; k < 4; ++k) accel[i + n * k] = s.accel[i][k];
    }
    size_t dims[2] = {n, 4};
    const Where accel_where{s.path, kAccelData};
    MatVar var(Mat_VarCreate(kAccelData, MAT_C_SINGLE, MAT_T_SINGLE, 2, dims, accel.data(),
                             MAT_F_DONT_COPY_DATA));
    if (var == nullptr) {
      return MatioFailure(StatusCode::kInternal, accel_where, "cannot create variable", call);
    }
    const int rc = Mat_VarWrite(mat, var.get(), MAT_COMPRESSION_NONE);
    if (rc != 0) return MatioFailure(StatusCode::kIOError, accel_where, "cannot write", call, rc);
    var.reset();

    HS_RETURN_IF_ERROR(WriteStringCell(mat, kNames, s.names, Where{s.path, kNames}, call));
    HS_RETURN_IF_ERROR(WriteStringCell(mat, kScenes, s.scenes, Where{s.path, kScenes}, call));
    HS_RETURN_IF_ERROR(
        WriteStringCell(mat, kSceneTypes, s.scene_types, Where{s.path, kSceneTypes}, call));

    const int close_rc = Mat_Close(s.mat.release());
    if (close_rc != 0) {
      std::error_code ec;
      std::filesystem::remove(s.partial_path, ec);
      return MatioFailure(StatusCode::kIOError, Where{s.partial_path}, "cannot close", call,
                          close_rc);
    }
  }
  return MoveIntoPlace(s.partial_path, s.path);
}

// =============================================================================================
// Small files: cell strings, numeric vectors, splits, class mapping.

StatusOr<std::vector<std::string>> ReadCellStrings(const std::string& path,
                                                   const std::string& variable) {
  HS_ASSIGN_OR_RETURN(const MatVersion version, SniffMatVersion(path));
  const Where where{path, variable};
  MatioCall call;
  if (version == MatVersion::kV73) {
    HS_ASSIGN_OR_RETURN(H5Id file, OpenMat73(path, call));
    HS_ASSIGN_OR_RETURN(H5Var cell, OpenH5Var(file.get(), where, call));
    return ReadH5CellStrings(cell, where, call);
  }
  HS_ASSIGN_OR_RETURN(MatFile mat, OpenMat5(path, call));
  HS_ASSIGN_OR_RETURN(MatVar var, ReadMat5Variable(mat.get(), where, call));
  return Mat5CellToStrings(var.get(), where);
}

StatusOr<std::vector<double>> ReadNumericVector(const std::string& path,
                                                const std::string& variable) {
  HS_ASSIGN_OR_RETURN(const MatVersion version, SniffMatVersion(path));
  const Where where{path, variable};
  MatioCall call;
  if (version == MatVersion::kV73) {
    HS_ASSIGN_OR_RETURN(H5Id file, OpenMat73(path, call));
    HS_ASSIGN_OR_RETURN(H5Var var, OpenH5Var(file.get(), where, call));
    return ReadH5Doubles(var, where, call);
  }
  HS_ASSIGN_OR_RETURN(MatFile mat, OpenMat5(path, call));
  HS_ASSIGN_OR_RETURN(MatVar var, ReadMat5Variable(mat.get(), where, call));
  return Mat5VectorAsDoubles(var.get(), where);
}

StatusOr<NumericMatrix> ReadNumericMatrix(const std::string& path, const std::string& variable) {
  HS_ASSIGN_OR_RETURN(const MatVersion version, SniffMatVersion(path));
  const Where where{path, variable};
  if (version == MatVersion::kV73)
    return Error(StatusCode::kInvalidArgument, where, "matrices are read from MAT v5 files only");
  MatioCall call;
  HS_ASSIGN_OR_RETURN(MatFile mat, OpenMat5(path, call));
  HS_ASSIGN_OR_RETURN(MatVar var, ReadMat5Variable(mat.get(), where, call));
  const Dims dims = DimsOf(var.get());
  if (dims.size() != 2) return ShapeError(dims, "a 2-D matrix", where);
  HS_ASSIGN_OR_RETURN(std::vector<double> column_major, Mat5NumericValues(var.get(), where));
  NumericMatrix m;
  m.rows = static_cast<int64_t>(dims[0]);
  m.cols = static_cast<int64_t>(dims[1]);
  m.values.resize(column_major.size());
  for (int64_t r = 0; r < m.rows; ++r)
    for (int64_t c = 0; c < m.cols; ++c) m.values[r * m.cols + c] = column_major[c * m.rows + r];
  return m;
}

namespace {

StatusOr<std::vector<int>> ToIndices(const std::vector<double>& values, const Where& where,
                                     int num_frames) {
  std::vector<int> out;
  out.reserve(values.size());
  std::set<int> seen;
  for (size_t i = 0; i < values.size(); ++i) {
    const double v = values[i];
    const std::string at = ElementPrefix(i);
    if (!(v >= 1.0 && v <= 2147483647.0) || v != std::floor(v)) {
      char text[32];
      std::snprintf(text, sizeof(text), "%g", v);
      return Error(StatusCode::kCorruption, where,
                   at + "value " + text + " is not a positive integer index");
    }
    const int index = static_cast<int>(v);
    if (num_frames > 0 && index > num_frames) {
      return Error(
          StatusCode::kCorruption, where,
          at + "index " + std::to_string(index) + " > " + std::to_string(num_frames) + " frames");
    }
    if (!seen.insert(index).second) {
      return Error(StatusCode::kCorruption, where,
                   at + "index " + std::to_string(index) + " repeated");
    }
    out.push_back(index);
  }
  return out;
}

}  // namespace

StatusOr<NyuSplits> ReadNyuSplits(const std::string& path, int num_frames) {
  HS_ASSIGN_OR_RETURN(const std::vector<double> train, ReadNumericVector(path, kTrainNdxs));
  HS_ASSIGN_OR_RETURN(const std::vector<double> test, ReadNumericVector(path, kTestNdxs));
  NyuSplits splits;
  HS_ASSIGN_OR_RETURN(splits.train, ToIndices(train, Where{path, kTrainNdxs}, num_frames));
  HS_ASSIGN_OR_RETURN(splits.test, ToIndices(test, Where{path, kTestNdxs}, num_frames));
  const std::set<int> train_set(splits.train.begin(), splits.train.end());
  for (size_t i = 0; i < splits.test.size(); ++i) {
    if (train_set.count(splits.test[i]) != 0) {
      return Error(
          StatusCode::kCorruption, Where{path, kTestNdxs},
          ElementPrefix(i) + "index " + std::to_string(splits.test[i]) + " is also in 'trainNdxs'");
    }
  }
  return splits;
}

Status WriteNyuSplits(const std::string& path, const NyuSplits& splits) {
  const std::string partial = PartialPath(path);
  {
    MatioCall call;
    MatFile mat(Mat_CreateVer(partial.c_str(), nullptr, MAT_FT_MAT5));
    if (mat == nullptr) {
      return MatioFailure(StatusCode::kIOError, Where{partial}, "cannot create MAT v5 file", call);
    }
    for (const auto& [name, indices] :
         {std::pair{kTrainNdxs, &splits.train}, std::pair{kTestNdxs, &splits.test}}) {
      std::vector<double> values(indices->begin(), indices->end());
      size_t dims[2] = {values.size(), 1};
      MatVar var(Mat_VarCreate(name, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims,
                               values.empty() ? nullptr : values.data(), MAT_F_DONT_COPY_DATA));
      const int rc = var == nullptr ? -1 : Mat_VarWrite(mat.get(), var.get(), MAT_COMPRESSION_NONE);
      if (rc != 0) {
        var.reset();
        mat.reset();
        std::error_code ec;
        std::filesystem::remove(partial, ec);
        return MatioFailure(StatusCode::kIOError, Where{path, name}, "cannot write", call, rc);
      }
    }
    const int close_rc = Mat_Close(mat.release());
    if (close_rc != 0) {
      std::error_code ec;
      std::filesystem::remove(partial, ec);
      return MatioFailure(StatusCode::kIOError, Where{partial}, "cannot close", call, close_rc);
    }
  }
  return MoveIntoPlace(partial, path);
}

StatusOr<NyuClassMapping40> ReadNyuClassMapping40(const std::string& path) {
  NyuClassMapping40 mapping;
  HS_ASSIGN_OR_RETURN(mapping.raw_names, ReadCellStrings(path, "allClassName"));
  HS_ASSIGN_OR_RETURN(mapping.class_names, ReadCellStrings(path, "className"));
  HS_ASSIGN_OR_RETURN(const std::vector<double> map, ReadNumericVector(path, "mapClass"));
  const Where where{path, "mapClass"};
  if (map.size() != mapping.raw_names.size()) {
    return Error(StatusCode::kInvalidArgument, where,
                 std::to_string(map.size()) + " entries, expected " +
                     std::to_string(mapping.raw_names.size()) + " (one per 'allClassName')");
  }
  mapping.map_class.reserve(map.size());
  for (size_t i = 0; i < map.size(); ++i) {
    const double v = map[i];
    if (!(v >= 1.0 && v <= static_cast<double>(mapping.class_names.size())) || v != std::floor(v)) {
      char text[32];
      std::snprintf(text, sizeof(text), "%g", v);
      return Error(StatusCode::kCorruption, where,
                   ElementPrefix(i) + "value " + text + " not a class in 1.." +
                       std::to_string(mapping.class_names.size()));
    }
    mapping.map_class.push_back(static_cast<int>(v));
  }
  return mapping;
}

}  // namespace hs
