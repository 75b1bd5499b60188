#include "lib/store/lmdb_env.h"

#include <lmdb.h>
#include <sys/stat.h>
#include <sys/statvfs.h>

#include <cerrno>
#include <filesystem>
#include <mutex>
#include <set>

#include <fmt/format.h>

namespace hs {
namespace {

std::mutex g_open_mu;
std::set<std::string>& OpenDirs() {
  static std::set<std::string> dirs;
  return dirs;
}

MDB_val ToVal(std::string_view s) {
  return MDB_val{s.size(), const_cast<char*>(s.data())};
}
std::string_view FromVal(const MDB_val& v) {
  return std::string_view(static_cast<const char*>(v.mv_data), v.mv_size);
}

// LMDB turns a short write (the disk filled up part-way through a page run) into EIO: with
// almost nothing left free on the store's file system, that EIO is the disk being full.
constexpr uint64_t kNearlyFullBytes = uint64_t{1} << 20;
int DiskFullAsEnospc(int rc, const std::string& dir) {
  if (rc != EIO) return rc;
  struct statvfs fs;
  if (statvfs(dir.c_str(), &fs) != 0) return rc;
  const uint64_t free_bytes = static_cast<uint64_t>(fs.f_bavail) * fs.f_frsize;
  return free_bytes < kNearlyFullBytes ? ENOSPC : rc;
}

}  // namespace

Status LmdbStatus(int rc, std::string_view context) {
  if (rc == MDB_SUCCESS) return Status::OK();
  const std::string what = fmt::format("{}: {}", context, mdb_strerror(rc));
  switch (rc) {
    case MDB_NOTFOUND:
    case ENOENT:
      return Status::NotFound(what);
    case MDB_CORRUPTED:
    case MDB_PAGE_NOTFOUND:
    case MDB_INVALID:
      return Status::Corruption(what + " (the store is damaged: restore it from a copy, or move "
                                       "it aside and rerun the stages)");
    case MDB_VERSION_MISMATCH:
      return Status::Corruption(what + " (the store was written by another LMDB version)");
    case MDB_MAP_FULL:
      return Status::FailedPrecondition(
          what + " (the store's map size is too small: rerun with a larger --map-size GIB or "
                 "the experiment's store { map_size_gib }; what was committed is kept)");
    case MDB_READERS_FULL:
    case MDB_TXN_FULL:
    case MDB_MAP_RESIZED:
    case MDB_BAD_RSLOT:
    case MDB_BAD_TXN:
    case EAGAIN:
    case EBUSY:
      return Status::FailedPrecondition(what);
    case MDB_BAD_VALSIZE:
    case EINVAL:
      return Status::InvalidArgument(what);
    case ENOSPC:
      return Status::IOError(what + " (the disk holding the store is full: free space there, "
                                    "then rerun; what was committed is kept)");
    case EACCES:
    case EPERM:
    case EROFS:
    case EIO:
    case ENOMEM:
      return Status::IOError(what);
    default:
      return Status::Internal(what);
  }
}

Environment::Environment(MDB_env* env, unsigned dbi, std::string dir, bool read_only)
    : env_(env), dbi_(dbi), dir_(std::move(dir)), read_only_(read_only) {}

Environment::~Environment() {
  mdb_env_close(env_);
  std::lock_guard lock(g_open_mu);
  OpenDirs().erase(dir_);
}

StatusOr<std::unique_ptr<Environment>> Environment::Open(const std::string& dir_in,
                                                           const EnvironmentOptions& options) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(dir_in, ec)) {
    if (!options.create || options.read_only)
      return Status::NotFound(fmt::format("{}: no store here (run a stage first)", dir_in));
    fs::create_directories(dir_in, ec);
    if (ec) return Status::IOError(fmt::format("{}: cannot create store: {}", dir_in, ec.message()));
  } else if (!fs::is_directory(dir_in, ec)) {
    return Status::InvalidArgument(fmt::format("{}: a store is a directory, this is a file", dir_in));
  } else if ((!options.create || options.read_only) &&
             !fs::exists(fs::path(dir_in) / "data.mdb", ec)) {
    // A folder without LMDB's data file (an empty one, say) holds no store either.
    return Status::NotFound(fmt::format("{}: no store here (run a stage first)", dir_in));
  }
  const std::string dir = fs::canonical(dir_in, ec).string();
  if (ec) return Status::IOError(fmt::format("{}: {}", dir_in, ec.message()));
  {
    std::lock_guard lock(g_open_mu);
    if (!OpenDirs().insert(dir).second)
      return Status::FailedPrecondition(fmt::format(
          "{}: store already open in this process (LMDB allows one environment per process)",
          dir));
  }
  auto unregister = [&dir] {
    std::lock_guard lock(g_open_mu);
    OpenDirs().erase(dir);
  };

  MDB_env* env = nullptr;
  auto fail = [&](int code, std::string_view what) -> Status {
    if (env != nullptr) mdb_env_close(env);
    unregister();
    return LmdbStatus(code, fmt::format("{}: {}", dir, what));
  };
  // One attempt at opening; on failure `env` is closed (LMDB requires it) and null.
  const char* step = "open";
  auto try_open = [&](unsigned flags) -> int {
    int code = mdb_env_create(&env);
    if (code != MDB_SUCCESS) {
      env = nullptr;
      step = "create";
      return code;
    }
    if ((code = mdb_env_set_mapsize(env, options.map_size)) != MDB_SUCCESS) step = "set map size";
    else if ((code = mdb_env_set_maxreaders(env, options.max_readers)) != MDB_SUCCESS)
      step = "set max readers";
    else if ((code = mdb_env_open(env, dir.c_str(), flags, 0644)) != MDB_SUCCESS) step = "open";
    if (code != MDB_SUCCESS) {
      mdb_env_close(env);
      env = nullptr;
    }
    return code;
  };
  // LMDB reads an empty data file opened read-only as a bad descriptor, not as a store.
  if (options.read_only && fs::exists(fs::path(dir) / "data.mdb", ec) &&
      fs::file_size(fs::path(dir) / "data.mdb", ec) == 0 && !ec) {
    unregister();
    return Status::Corruption(fmt::format(
        "{}: data.mdb is empty (never written, or truncated): nothing to read; rerun the stages "
        "into it, or restore it from a copy", dir));
  }
  unsigned flags = MDB_NOTLS | MDB_NORDAHEAD;
  if (options.read_only) flags |= MDB_RDONLY;
  if (!options.durable) flags |= MDB_NOSYNC;
  int rc = try_open(flags);
  const bool denied = rc == EACCES || rc == EPERM || rc == EROFS;
  bool lockless = false;
  if (denied && options.read_only) {
    // A store this process may read but not write (another user's, a read-only mount): LMDB
    // cannot take a reader slot in lock.mdb, so read without the lock file. Safe while no one
    // writes; a writer running meanwhile could change pages under a long read.
    rc = try_open(flags | MDB_NOLOCK);
    lockless = rc == MDB_SUCCESS;
  } else if (denied) {
    unregister();
    return Status::IOError(fmt::format(
        "{}: cannot open the store for writing ({}): it is read-only for this process; fix "
        "its permissions to run stages (tools that only read can still open it)",
        dir, mdb_strerror(rc)));
  }
  if (rc == ENOENT && options.read_only && fs::exists(fs::path(dir) / "data.mdb", ec)) {
    unregister();
    return Status::Corruption(fmt::format(
        "{}: data.mdb is empty (never written, or truncated): nothing to read; rerun the stages "
        "into it, or restore it from a copy", dir));
  }
  if (rc != MDB_SUCCESS) return fail(rc, step);
  // A data file shorter than its own pages (truncated by a full disk, a bad copy) would fault
  // the process on the first read of a missing page: refuse it instead.
  {
    MDB_envinfo info;
    MDB_stat stat;
    if ((rc = mdb_env_info(env, &info)) != MDB_SUCCESS) return fail(rc, "info");
    if ((rc = mdb_env_stat(env, &stat)) != MDB_SUCCESS) return fail(rc, "stat");
    const uint64_t needed = static_cast<uint64_t>(info.me_last_pgno + 1) * stat.ms_psize;
    const fs::path data = fs::path(dir) / "data.mdb";
    const uint64_t have = fs::file_size(data, ec);
    if (!ec && have < needed) {
      mdb_env_close(env);
      unregister();
      return Status::Corruption(fmt::format(
          "{}: truncated ({} bytes, its pages need {}): the store is damaged; restore it from "
          "a copy, or move it aside and rerun the stages", data.string(), have, needed));
    }
  }
  // Reader slots left by processes that were killed would otherwise pin old pages forever.
  int dead = 0;
  if (!lockless) mdb_reader_check(env, &dead);

  MDB_txn* txn = nullptr;
  if ((rc = mdb_txn_begin(env, nullptr, options.read_only ? MDB_RDONLY : 0, &txn)) != MDB_SUCCESS)
    return fail(rc, "begin");
  MDB_dbi dbi = 0;
  if ((rc = mdb_dbi_open(txn, nullptr, 0, &dbi)) != MDB_SUCCESS) {
    mdb_txn_abort(txn);
    return fail(rc, "open database");
  }
  if ((rc = mdb_txn_commit(txn)) != MDB_SUCCESS) return fail(rc, "commit");
  return std::unique_ptr<Environment>(new Environment(env, dbi, dir, options.read_only));
}

StatusOr<std::unique_ptr<Transaction>> Environment::BeginWrite() {
  if (read_only_)
    return Status::FailedPrecondition(fmt::format("{}: store opened read-only", dir_));
  MDB_txn* txn = nullptr;
  int rc = mdb_txn_begin(env_, nullptr, 0, &txn);
  if (rc == MDB_MAP_RESIZED) {  // another process grew the map: adopt its size and retry
    mdb_env_set_mapsize(env_, 0);
    rc = mdb_txn_begin(env_, nullptr, 0, &txn);
  }
  if (rc != MDB_SUCCESS) return LmdbStatus(rc, fmt::format("{}: begin write", dir_));
  return std::unique_ptr<Transaction>(new Transaction(txn, dbi_, true, dir_));
}

StatusOr<std::unique_ptr<Transaction>> Environment::BeginRead() {
  MDB_txn* txn = nullptr;
  int rc = mdb_txn_begin(env_, nullptr, MDB_RDONLY, &txn);
  if (rc == MDB_MAP_RESIZED) {
    mdb_env_set_mapsize(env_, 0);
    rc = mdb_txn_begin(env_, nullptr, MDB_RDONLY, &txn);
  }
  if (rc != MDB_SUCCESS) return LmdbStatus(rc, fmt::format("{}: begin read", dir_));
  return std::unique_ptr<Transaction>(new Transaction(txn, dbi_, false, dir_));
}

StatusOr<EnvironmentStats> Environment::Stats() {
  MDB_envinfo info;
  MDB_stat stat;
  int rc = mdb_env_info(env_, &info);
  if (rc != MDB_SUCCESS) return LmdbStatus(rc, fmt::format("{}: info", dir_));
  rc = mdb_env_stat(env_, &stat);
  if (rc != MDB_SUCCESS) return LmdbStatus(rc, fmt::format("{}: stat", dir_));
  EnvironmentStats s;
  s.map_size = info.me_mapsize;
  s.page_size = stat.ms_psize;
  s.used_bytes = static_cast<uint64_t>(info.me_last_pgno + 1) * stat.ms_psize;
  s.readers_used = info.me_numreaders;
  s.max_readers = info.me_maxreaders;
  // Per-database counts come from the main database's own stat inside a read transaction.
  HS_ASSIGN_OR_RETURN(auto txn, BeginRead());
  MDB_stat db;
  rc = mdb_stat(txn->txn_, dbi_, &db);
  if (rc != MDB_SUCCESS) return LmdbStatus(rc, fmt::format("{}: stat", dir_));
  s.entries = db.ms_entries;
  s.depth = db.ms_depth;
  std::error_code ec;
  s.file_bytes = std::filesystem::file_size(std::filesystem::path(dir_) / "data.mdb", ec);
  return s;
}

Transaction::~Transaction() { Abort(); }

void Transaction::Abort() {
  if (txn_ != nullptr) {
    mdb_txn_abort(txn_);
    txn_ = nullptr;
  }
}

Status Transaction::Put(std::string_view key, std::string_view value) {
  if (txn_ == nullptr) return Status::FailedPrecondition(fmt::format("{}: transaction ended", dir_));
  MDB_val k = ToVal(key), v = ToVal(value);
  return LmdbStatus(DiskFullAsEnospc(mdb_put(txn_, dbi_, &k, &v, 0), dir_),
                    fmt::format("{}: put '{}'", dir_, key));
}

Status Transaction::Get(std::string_view key, std::string_view* value) {
  if (txn_ == nullptr) return Status::FailedPrecondition(fmt::format("{}: transaction ended", dir_));
  MDB_val k = ToVal(key), v;
  const int rc = mdb_get(txn_, dbi_, &k, &v);
  if (rc == MDB_NOTFOUND) return Status::NotFound(fmt::format("{}: no key '{}'", dir_, key));
  HS_RETURN_IF_ERROR(LmdbStatus(rc, fmt::format("{}: get '{}'", dir_, key)));
  *value = FromVal(v);
  return Status::OK();
}

Status Transaction::Delete(std::string_view key) {
  if (txn_ == nullptr) return Status::FailedPrecondition(fmt::format("{}: transaction ended", dir_));
  MDB_val k = ToVal(key);
  const int rc = mdb_del(txn_, dbi_, &k, nullptr);
  if (rc == MDB_NOTFOUND) return Status::NotFound(fmt::format("{}: no key '{}'", dir_, key));
  return LmdbStatus(rc, fmt::format("{}: delete '{}'", dir_, key));
}

Status Transaction::Commit() {
  if (txn_ == nullptr) return Status::FailedPrecondition(fmt::format("{}: transaction ended", dir_));
  const int rc = DiskFullAsEnospc(mdb_txn_commit(txn_), dir_);
  txn_ = nullptr;  // committed or failed, LMDB has freed it either way
  return LmdbStatus(rc, fmt::format("{}: commit", dir_));
}

StatusOr<std::unique_ptr<Cursor>> Transaction::OpenCursor() {
  MDB_cursor* c = nullptr;
  const int rc = mdb_cursor_open(txn_, dbi_, &c);
  if (rc != MDB_SUCCESS) return LmdbStatus(rc, fmt::format("{}: open cursor", dir_));
  return std::unique_ptr<Cursor>(new Cursor(c, dir_));
}

Cursor::~Cursor() { mdb_cursor_close(cursor_); }

Status Cursor::Step(int op, std::string_view target) {
  MDB_val k = ToVal(target), v{0, nullptr};
  const int rc = mdb_cursor_get(cursor_, &k, &v, static_cast<MDB_cursor_op>(op));
  if (rc == MDB_NOTFOUND) {
    valid_ = false;
    return Status::OK();
  }
  HS_RETURN_IF_ERROR(LmdbStatus(rc, fmt::format("{}: cursor", dir_)));
  valid_ = true;
  key_ = FromVal(k);
  value_ = FromVal(v);
  return Status::OK();
}

Status Cursor::Seek(std::string_view target) {
  if (target.empty()) return SeekToFirst();
  return Step(MDB_SET_RANGE, target);
}
Status Cursor::SeekToFirst() { return Step(MDB_FIRST, {}); }
Status Cursor::Next() { return Step(MDB_NEXT, {}); }

Status ScanPrefix(Transaction& txn, std::string_view prefix,
                  const std::function<bool(std::string_view, std::string_view)>& fn) {
  HS_ASSIGN_OR_RETURN(auto cursor, txn.OpenCursor());
  HS_RETURN_IF_ERROR(cursor->Seek(prefix));
  while (cursor->Valid() && cursor->key().substr(0, prefix.size()) == prefix) {
    if (!fn(cursor->key(), cursor->value())) break;
    HS_RETURN_IF_ERROR(cursor->Next());
  }
  return Status::OK();
}

}  // namespace hs
