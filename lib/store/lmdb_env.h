// The LMDB environment under the artifact store: one directory, one memory map, one unnamed
// database holding every key ("<stage>/<hex>/<item>"; key spaces are prefixes).
//
// Thread-safety and processes: open an Environment once per process per directory (a second
// Open of the same directory in one process is FailedPrecondition), and never use it across
// fork(). Several processes may open the same directory at once: LMDB serialises writers (one
// write transaction at a time, others wait) and readers never block. A write Transaction
// belongs to the thread that began it; read transactions may be used from any one thread at a
// time (MDB_NOTLS). Every LMDB return code goes through LmdbStatus().
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "lib/core/status.h"

struct MDB_env;
struct MDB_txn;
struct MDB_cursor;

namespace hs {

// The one adapter from an LMDB return code to a Status; `context` names the store and key.
Status LmdbStatus(int rc, std::string_view context);

struct EnvironmentOptions {
  // Size of the memory map in bytes: the most the store can ever hold. The file is sparse, so a
  // large map costs no disk until used. Default 64 GiB.
  uint64_t map_size = uint64_t{64} << 30;
  // Open for reading only (no lock file writes beyond reader slots). A store this process may
  // not write (another user's, a read-only mount) is then read without the lock file. Opening
  // such a store for writing is IOError saying it is read-only. Default false.
  bool read_only = false;
  // Create the directory if missing. Default true.
  bool create = true;
  // fsync on every commit: false risks losing the last commits on an OS crash (never on a
  // process crash). Default true.
  bool durable = true;
  // Reader slots (concurrent read transactions across all processes). Default 126.
  unsigned max_readers = 126;
};

struct EnvironmentStats {
  uint64_t map_size = 0;        // bytes
  uint64_t used_bytes = 0;      // pages in use * page size
  uint64_t file_bytes = 0;      // size of data.mdb on disk (apparent)
  uint64_t entries = 0;         // keys
  uint32_t depth = 0;           // B-tree depth
  uint32_t page_size = 0;
  uint32_t readers_used = 0;
  uint32_t max_readers = 0;
};

class Transaction;

class Environment {
 public:
  // A data.mdb shorter than its own pages (truncated) or not an LMDB file is Corruption naming
  // it, refused before anything reads it.
  static StatusOr<std::unique_ptr<Environment>> Open(const std::string& dir,
                                                      const EnvironmentOptions& options);
  ~Environment();
  Environment(const Environment&) = delete;
  Environment& operator=(const Environment&) = delete;

  StatusOr<std::unique_ptr<Transaction>> BeginWrite();
  StatusOr<std::unique_ptr<Transaction>> BeginRead();

  StatusOr<EnvironmentStats> Stats();
  const std::string& dir() const { return dir_; }
  bool read_only() const { return read_only_; }

 private:
  Environment(MDB_env* env, unsigned dbi, std::string dir, bool read_only);
  MDB_env* env_;
  unsigned dbi_;
  std::string dir_;
  bool read_only_;
};

class Cursor;

// A transaction; destroyed without Commit() it aborts (nothing it wrote is kept).
class Transaction {
 public:
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;

  Status Put(std::string_view key, std::string_view value);
  // Zero-copy read: the view stays valid until the transaction ends or writes again.
  Status Get(std::string_view key, std::string_view* value);
  // NotFound when absent.
  Status Delete(std::string_view key);
  // A full disk is IOError "No space left on device" saying so, also when LMDB saw it as a
  // short write (EIO) and the store's file system has under 1 MiB free.
  Status Commit();
  void Abort();

  StatusOr<std::unique_ptr<Cursor>> OpenCursor();
  bool writable() const { return writable_; }
  const std::string& store_dir() const { return dir_; }

 private:
  friend class Environment;
  Transaction(MDB_txn* txn, unsigned dbi, bool writable, std::string dir)
      : txn_(txn), dbi_(dbi), writable_(writable), dir_(std::move(dir)) {}
  MDB_txn* txn_;
  unsigned dbi_;
  bool writable_;
  std::string dir_;
};

// Walks keys in order. Use Seek(prefix) then Next() while Valid() && key starts with prefix.
class Cursor {
 public:
  ~Cursor();
  Cursor(const Cursor&) = delete;
  Cursor& operator=(const Cursor&) = delete;

  // Positions at the first key >= target.
  Status Seek(std::string_view target);
  Status SeekToFirst();
  Status Next();
  bool Valid() const { return valid_; }
  std::string_view key() const { return key_; }
  std::string_view value() const { return value_; }

 private:
  friend class Transaction;
  Cursor(MDB_cursor* cursor, std::string dir) : cursor_(cursor), dir_(std::move(dir)) {}
  Status Step(int op, std::string_view target);
  MDB_cursor* cursor_;
  std::string dir_;
  bool valid_ = false;
  std::string_view key_;
  std::string_view value_;
};

// Visits every key starting with `prefix`, in order; stops early when fn returns false.
Status ScanPrefix(Transaction& txn, std::string_view prefix,
                  const std::function<bool(std::string_view key, std::string_view value)>& fn);

}  // namespace hs
