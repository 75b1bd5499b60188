#include "lib/store/lmdb_env.h"

#include <lmdb.h>
#include <sys/stat.h>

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
    case MDB_VERSION_MISMATCH:
      return Status::Corruption(what);
    case MDB_MAP_FULL:
      return Status::FailedPrecondition(
          what + " (the store's map size is too small: raise it with --map-size or "
                 "store { map_size_gib } )");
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
    case EACCES:
    case EPERM:
    case ENOSPC:
    case EIO:
    case EROFS:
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
  int rc = mdb_env_create(&env);
  if (rc != MDB_SUCCESS) {
    unregister();
    return LmdbStatus(rc, dir);
  }
  auto fail = [&](int code, std::string_view what) -> Status {
    mdb_env_close(env);
    unregister();
    return LmdbStatus(code, fmt::format("{}: {}", dir, what));
  };
  if ((rc = mdb_env_set_mapsize(env, options.map_size)) != MDB_SUCCESS)
    return fail(rc, "set map size");
  if ((rc = mdb_env_set_maxreaders(env, options.max_readers)) != MDB_SUCCESS)
    return fail(rc, "set max readers");
  unsigned flags = MDB_NOTLS | MDB_NORDAHEAD;
  if (options.read_only) flags |= MDB_RDONLY;
  if (!options.durable) flags |= MDB_NOSYNC;
  if ((rc = mdb_env_open(env, dir.c_str(), flags, 0644)) != MDB_SUCCESS) return fail(rc, "open");
  // Reader slots left by processes that were killed would otherwise pin old pages forever.
  int dead = 0;
  mdb_reader_check(env, &dead);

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
  return LmdbStatus(mdb_put(txn_, dbi_, &k, &v, 0), fmt::format("{}: put '{}'", dir_, key));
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
  const int rc = mdb_txn_commit(txn_);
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
